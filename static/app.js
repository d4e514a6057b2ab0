// The pendant page: wires the live state, status, jog, teach, E-stop and the 3D view.

import { api, identity } from "./api.js";
import { GamepadJog } from "./gamepad.js";
import { Jogger } from "./jog.js";
import { PendantLink } from "./link.js";
import { describe, plain } from "./messages.js";
import { Recorder } from "./recorder.js";
import { SpeedControl } from "./speed.js";
import { Teach } from "./teach.js";
import { EmbeddedView, viewHidden, wireHideButtons, wireViewButtons } from "./viewer.js";

const $ = (id) => document.getElementById(id);
const fmt = (v, d = 1) => (typeof v === "number" ? v.toFixed(d) : "–");

// ---- messages -------------------------------------------------------------------------------
// A refusal stays until its cause is resolved (see messages.js) or the person dismisses it;
// a notice (something that worked) goes after a few seconds.
let state = null; // the last live state
let embedded = null; // the page's own 3D view (viewer.js)
let socketOnline = false;
let statesIn = 0; // states received so far
let bannerTimer = null;
let shown = null; // {kind, resolved, until}
function banner(text, kind, resolved = null, own = false) {
  // a notice never hides a refusal whose cause is still there, unless it is the result of
  // the person's own action (which is what they are looking for)
  if (kind === "notice" && !own && shown && shown.kind === "error" && !$("banner").hidden &&
      (shown.resolved ? !isResolved(shown) : performance.now() < shown.until)) return;
  // its cause is judged only on states that came after it (an event can overtake the state)
  shown = { kind, resolved, until: performance.now() + 9000, after: statesIn };
  $("banner-text").textContent = text;
  $("banner").className = kind === "notice" ? "banner notice" : "banner";
  $("banner").hidden = false;
  clearTimeout(bannerTimer);
  // a refusal with a known cause waits for it (checked at every state); others time out
  if (kind === "notice" || !resolved) {
    bannerTimer = setTimeout(() => { $("banner").hidden = true; }, kind === "notice" ? 4000 : 9000);
  }
}
function isResolved(m) {
  return !!(m && m.resolved && state && statesIn > m.after &&
    m.resolved(state, identity.tag, socketOnline));
}
/** A refusal or failure, in a hobbyist's words; it goes when its cause does. */
function notify(err) {
  const d = describe(err, state);
  banner(d.text, "error", d.resolved);
}
const info = (text, own = false) => banner(plain(text), "notice", null, own);
$("banner-close").addEventListener("click", () => { $("banner").hidden = true; });

async function call(method, path, body, okText) {
  try {
    const r = await api(method, path, body);
    if (okText) info(okText, true);
    return r;
  } catch (e) {
    notify(e);
    return undefined;
  }
}

/** A robot file's joint name as a person reads it: "wrist_roll" -> "Wrist roll". */
const human = (n) => { const t = String(n).replace(/[_-]+/g, " ").trim(); return t[0].toUpperCase() + t.slice(1); };

// ---- robot model ----------------------------------------------------------------------------
let jointNames = ["Base", "Shoulder", "Elbow", "Wrist roll", "Wrist pitch"];
try {
  const robot = await api("GET", "/robot");
  if (robot && Array.isArray(robot.joints)) {
    jointNames = robot.joints.map((j, i) => human((j && (j.label || j.name)) || `J${i + 1}`));
  }
} catch (e) {
  notify(e);
}

// ---- parts ----------------------------------------------------------------------------------
const link = new PendantLink();
const jogger = new Jogger({ link, notify, container: $("jog-rows"), jointNames });
const teach = new Teach({ notify, info, currentState: () => (stale ? null : state) });
teach.refresh();
window.addEventListener("armpendant:taught", () => teach.refresh()); // a restore (backup.js)
new Recorder({
  link, info, notify,
  addStep: (step) => teach.addStep(step),
  saveAsNew: (steps, name) => teach.saveAsNewProgram(steps, name),
});

const readout = $("joint-readout");
const jointOuts = [...jointNames, "gripper"].map((n, i) => {
  const cell = document.createElement("div");
  const label = document.createElement("small");
  label.textContent = i < 5 ? `J${i + 1}` : "grip";
  label.title = n;
  const out = document.createElement("output");
  out.id = i < 5 ? `joint-${i + 1}` : "joint-gripper";
  out.textContent = "–";
  cell.append(label, out);
  readout.append(cell);
  return out;
});

// ---- live state -----------------------------------------------------------------------------
let pending = false;
let lastMessage = null;

function renderState() {
  pending = false;
  const s = state;
  if (!s || stale) return;
  (s.joints || []).forEach((v, i) => { if (jointOuts[i]) jointOuts[i].textContent = fmt(v); });
  jointOuts[5].textContent = fmt(s.gripper);
  const p = (s.tcp && s.tcp.position) || [];
  const ypr = (s.tcp && s.tcp.ypr) || [];
  ["x", "y", "z"].forEach((k, i) => { $(`tcp-${k}`).textContent = fmt(p[i]); });
  ["yaw", "pitch", "roll"].forEach((k, i) => { $(`tcp-${k}`).textContent = fmt(ypr[i]); });

  const ls = (s.link && s.link.status) || "unknown";
  $("link-status").dataset.state = ls;
  $("link-status").textContent = `arm: ${ls}`;
  // why the arm is not connected, with what to do (the server's words), and its firmware
  const problem = ls !== "connected" && s.link && s.link.problem;
  $("link-problem").hidden = !problem;
  if (problem) $("link-problem").textContent = `The arm is not connected: ${problem}`;
  const fw = s.link && s.link.firmware;
  $("arm-firmware").textContent = fw
    ? `${fw}, protocol ${s.link.protocol} (the protocol this pendant speaks)` : "not connected";
  $("mode").textContent = s.mode;
  $("mode").dataset.mode = s.mode;

  // the state names the holder by a tag, never by its client id (that is the holder's
  // secret); the server tells this tab its own tag in the WebSocket hello reply
  const owner = s.control && s.control.owner;
  const mine = !!owner && owner === identity.tag;
  const cs = $("control-status");
  cs.dataset.state = mine ? "mine" : owner ? "other" : "free";
  cs.textContent = mine ? "control: you" : owner
    ? `control: ${s.control.owner_name || owner}` : "control: free";
  // free or held elsewhere: an explicit button (a first jog no longer takes it unasked)
  $("btn-take-control").hidden = mine;
  $("btn-release-control").hidden = !mine;

  // a pose can only be confirmed to a connected arm
  $("confirm-bar").hidden = s.confirmed !== false || s.estop || ls !== "connected";
  $("btn-estop").classList.toggle("latched", !!s.estop);
  $("btn-reset").hidden = !s.estop;

  speed.update(s.speed_percent);
  $("gripper-out").textContent = fmt(s.gripper, 0);
  jogger.update(s);
  teach.update(s.program);
  if (!$("banner").hidden && shown && shown.kind === "error" && isResolved(shown)) {
    $("banner").hidden = true; // its cause is resolved
  }
  if (s.message && s.message !== lastMessage && !$("banner-text").textContent.includes(s.message)) {
    info(s.message);
  }
  lastMessage = s.message;
}

// ---- stale state: the server gone (socket closed or silent), nothing shown looks live ----
const STALE_MS = 1500; // the state comes at 50 Hz: this long without one means it is gone
let lastStateAt = 0;
let stale = false;
function setStale(on) {
  if (on === stale) return;
  stale = on;
  document.body.classList.toggle("stale", on);
  // controls that need the server do nothing while it is gone; the E-stop stays live
  document.querySelector(".controls").inert = on;
  $("btn-take-control").disabled = on;
  $("btn-release-control").disabled = on;
  $("btn-confirm").disabled = on;
  if (on) {
    jogger.stop("connection lost");
    $("link-status").dataset.state = "unknown";
    $("link-status").textContent = "arm: unknown";
    $("mode").textContent = "no data";
    $("mode").dataset.mode = "";
    $("control-status").dataset.state = "unknown";
    $("control-status").textContent = "control: unknown";
    $("confirm-bar").hidden = true; // what the pose needs is not known now
  } else {
    teach.refresh(); // lists may have changed while we were away
  }
}
setStale(true); // until the first state arrives
setInterval(() => {
  if (!stale && performance.now() - lastStateAt > STALE_MS) {
    setStale(true);
    if (!socketOnline) notify({ code: "network", message: "server gone" });
  }
}, 250);

link.addEventListener("state", (ev) => {
  state = ev.detail;
  statesIn += 1;
  lastStateAt = performance.now();
  setStale(false);
  window.__pendant.state = state;
  if (!pending) {
    pending = true;
    requestAnimationFrame(renderState);
    setTimeout(() => { if (pending) renderState(); }, 100); // rAF pauses in hidden tabs
  }
});
link.addEventListener("hello", (ev) => {
  identity.tag = ev.detail.tag;
  if (state) renderState();
});
link.addEventListener("error", (ev) => {
  const m = ev.detail;
  if (m.ref && jogger.isHeldRef(m.ref)) jogger.stop("refused");
  notify(m);
});
link.addEventListener("event", (ev) => {
  const m = ev.detail;
  // states render at the next frame, events at once: draw the state that came before this
  // event first, so the page shows them in the order the server sent them
  if (pending) renderState();
  if (m.event === "program_done") teach.finished(m.message, m.result);
  if (m.event === "estop") notify({ code: "estop", message: m.message || "E-stop latched" });
  else if (m.event === "lost" && !$("link-problem").hidden) { /* the line above says why */ }
  else info(m.message || m.event);
});
let viewLost = false;
link.addEventListener("socket", (ev) => {
  const st = ev.detail.state;
  socketOnline = st === "open";
  if (st === "closed") {
    setStale(true);
    notify({ code: "network", message: "server gone" });
    viewLost = true;
  } else if (st === "open" && viewLost && embedded && !viewHidden()) {
    viewLost = false;
    embedded.load(); // a restarted server knows no view key of before
  }
  const el = $("socket-status");
  el.dataset.state = st === "open" ? "connected" : st === "closed" ? "lost" : "connecting";
  el.textContent = st === "open" ? "pendant: online" : st === "closed" ? "pendant: offline" : "pendant: …";
});
link.addEventListener("jogended", (ev) => {
  jogger.ended();
  const r = ev.detail.reason;
  if (r === "connection lost" || r === "not connected") {
    notify({ code: "jog_stopped", message: `jog stopped: ${r}` });
  } else if (r === "deadman") {
    notify({ code: "jog_stopped", message: "jog stopped: this page sent no heartbeat for " +
      "the deadman time (it was busy or frozen). Lift your finger and press again." });
  }
});

// ---- controls -------------------------------------------------------------------------------
function segment(attr, onPick) {
  document.querySelectorAll(`[data-${attr}]`).forEach((b) => {
    b.addEventListener("click", () => {
      document.querySelectorAll(`[data-${attr}]`).forEach((x) =>
        x.setAttribute("aria-pressed", String(x === b)));
      onPick(b.dataset[attr]);
    });
  });
}
segment("space", (v) => {
  jogger.setSpace(v);
  $("frame-seg").hidden = v !== "cartesian";
  if (state) jogger.update(state);
});
$("frame-seg").hidden = true;
segment("frame", (v) => jogger.setFrame(v));
segment("jogmode", (v) => {
  jogger.setMode(v);
  $("step-size").hidden = v !== "step";
});
$("step-size").addEventListener("change", () => jogger.setStepSize(Number($("step-size").value)));

document.querySelectorAll("[data-tab]").forEach((b) => {
  b.addEventListener("click", () => {
    document.querySelectorAll("[data-tab]").forEach((x) => {
      x.setAttribute("aria-selected", String(x === b));
      $(`tab-${x.dataset.tab}`).hidden = x !== b;
    });
    if (b.dataset.tab !== "jog") jogger.stop("tab change");
  });
});

const speed = new SpeedControl({ input: $("speed"), output: $("speed-out"), notify });

$("btn-grip-open").addEventListener("click", () => call("POST", "/gripper", { action: "open" }));
$("btn-grip-close").addEventListener("click", () => call("POST", "/gripper", { action: "close" }));
$("btn-grip-set").addEventListener("click", () => {
  const v = Number($("grip-angle").value);
  if ($("grip-angle").value === "" || !Number.isFinite(v)) {
    notify(new Error("type the gripper angle in degrees, then Set"));
    return;
  }
  call("POST", "/gripper", { angle: v }); // the server checks the robot's gripper range
});
$("btn-stop").addEventListener("click", () => { jogger.stop("stop"); call("POST", "/stop", {}); });
$("btn-confirm").addEventListener("click", () => call("POST", "/confirm", {}, "power-up pose confirmed"));
$("btn-take-control").addEventListener("click", () => {
  const owner = state && state.control && state.control.owner;
  call("POST", "/control", { action: owner ? "takeover" : "acquire" }, "you have control");
});
$("btn-release-control").addEventListener("click", () =>
  call("POST", "/control", { action: "release" }, "control released"));

// ---- this device's name: what other devices see as the control owner --------------------
function showDeviceName() { $("device-name").textContent = identity.name; }
showDeviceName();
$("btn-device-name").addEventListener("click", async () => {
  const name = (prompt("Name this device (others see it when it has control):", identity.name) || "")
    .trim().slice(0, 64);
  if (!name || name === identity.name) return;
  identity.name = name;
  localStorage.setItem("armpendant.name", name);
  link.setName(name);
  showDeviceName();
  // holding control: the owner's name others see changes now (REST sends the new name)
  const owner = state && state.control && state.control.owner;
  if (owner && owner === identity.tag) await call("POST", "/control", { action: "acquire" });
  info(`this device is now called "${name}"`, true);
});

function estop() {
  jogger.stop("E-stop");
  link.send({ type: "estop" }); // fastest path; REST as well in case the socket is down
  call("POST", "/estop", {});
}
$("btn-estop").addEventListener("pointerdown", (e) => { e.preventDefault(); estop(); });
new GamepadJog({ link, jogger, estop });
$("btn-estop").addEventListener("keydown", (e) => { if (e.key === "Enter") estop(); });
$("btn-reset").addEventListener("click", () => call("POST", "/reset", {}, "E-stop reset"));

/** Returns true when the key was one of the pendant's shortcuts. */
function onKey(e, down) {
  if (e.code === "Escape") { if (down) estop(); return true; }
  const t = e.target;
  if (t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA")) {
    return false;
  }
  if (jogger.key(e, down)) return true;
  const cmd = { Space: ["POST", "/stop", {}], KeyO: ["POST", "/gripper", { action: "open" }],
    KeyC: ["POST", "/gripper", { action: "close" }] }[e.code];
  if (!cmd) return false;
  if (down && !e.repeat) {
    if (e.code === "Space") jogger.stop("stop");
    call(...cmd);
  }
  return true;
}
/** Shortcuts work wherever the focus is: the page or the (same-origin) 3D view inside it,
 * where they take precedence over the viewer's own camera keys. */
function listenKeys(target) {
  for (const [type, down] of [["keydown", true], ["keyup", false]]) {
    target.addEventListener(type, (e) => {
      if (onKey(e, down)) { e.preventDefault(); e.stopImmediatePropagation(); }
    }, { capture: true });
  }
}
listenKeys(document);
$("viewer").addEventListener("load", () => {
  try { listenKeys($("viewer").contentWindow); } catch { /* not same-origin: no shortcuts */ }
});

// ---- 3D view --------------------------------------------------------------------------------
function softwareWebGL() {
  try {
    const gl = document.createElement("canvas").getContext("webgl");
    if (!gl) return true;
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    const name = ext ? String(gl.getParameter(ext.UNMASKED_RENDERER_WEBGL)) : "";
    const lose = gl.getExtension("WEBGL_lose_context");
    if (lose) lose.loseContext();
    return /swiftshader|llvmpipe|softpipe|software/i.test(name);
  } catch {
    return false;
  }
}
(async () => {
  let ok = false;
  try { ok = (await fetch("viser/", { method: "HEAD" })).ok; } catch { ok = false; }
  if (ok) {
    // Software WebGL (no GPU, e.g. a headless test browser) draws on the page's main thread:
    // fewer frames and pixels there keep the page responsive.
    const soft = softwareWebGL();
    const q = soft ? "&fps=8&fixedDpr=0.5" : "&fps=30";
    embedded = new EmbeddedView($("viewer"), `embed=1&hideViserLogo${q}`);
    const closeMenu = wireViewButtons(embedded, $("viewer-view"), $("viewer-views"));
    wireHideButtons(embedded, {
      pane: $("viewer").closest(".viewer-pane"), frame: $("viewer"), off: $("viewer-off"),
      offText: $("viewer-off-text"), show: $("viewer-show"), hide: $("viewer-hide"),
      closeMenu, buttons: [$("viewer-view"), $("viewer-full")],
    });
    if (!viewHidden()) await embedded.load();
  } else {
    $("viewer").hidden = true;
    $("viewer-off").hidden = false;
    $("viewer-full").hidden = true;
    $("viewer-view").hidden = true;
  }
})();

window.__pendant = { link, jogger, teach, state: null, identity, view: () => embedded };
