// The bring-up wizard (issue 13 item 2, docs/bring-up.md): trim each servo against the
// reference pose (the 3D view's ghost) in 1 us and 10 us nudges, hold to repeat; capture the
// travel limits and the gripper's open and closed angles. The server checks everything (only
// the client in control, only at rest, values in range); this page only asks and shows.

import { api } from "./api.js";
import { plain } from "./messages.js";

const $ = (id) => document.getElementById(id);
const REPEAT_AFTER_MS = 400; // a held nudge starts repeating after this
const REPEAT_EVERY_MS = 120;
const BACK_OFF_DEG = 2; // the margin a "step back" jogs away from a physical stop

let info = null; // GET /bringup
let robot = null; // GET /robot

function say(text) { $("setup-msg").textContent = text; }

function option(value, text) {
  const o = document.createElement("option");
  o.value = String(value);
  o.textContent = text;
  return o;
}

const channel = () => Number($("setup-channel").value);
const joint = () => Number($("limit-joint").value);
const fmt = (v) => (Math.round(v * 10) / 10).toFixed(1);

function render() {
  if (!info) return;
  const ch = channel();
  $("trim-out").textContent = `${info.trims_us[ch - 1]} µs`;
  const j = joint();
  const [lo, hi] = info.limits[j - 1];
  $("limit-out").textContent =
    `${fmt(lo)} … ${fmt(hi)}°${info.captured[j - 1] ? " (captured)" : " (robot file)"}`;
  const g = info.gripper;
  $("grip-range-out").textContent = `open ${fmt(g.open)}°, closed ${fmt(g.closed)}°`;
}

async function refresh() {
  try {
    if (!robot) robot = await api("GET", "/robot");
    info = await api("GET", "/bringup");
  } catch (e) {
    say(`Set-up not available: ${plain(e.message || String(e))}`);
    return;
  }
  if (!$("setup-channel").options.length) {
    const names = [...robot.joints.map((j) => j.name), "gripper"];
    $("setup-channel").replaceChildren(...names.map((n, i) => option(i + 1, `${i + 1}: ${n}`)));
    $("limit-joint").replaceChildren(
      ...robot.joints.map((j, i) => option(i + 1, `Joint ${i + 1}: ${j.name}`)));
  }
  render();
}

/** One request; its reply's bringup state is shown. Refusals say why in plain words. */
let inFlight = 0; // requests under way, as data-busy on the panel (tests wait on it)

async function send(path, body, done) {
  inFlight += 1;
  $("tab-setup").dataset.busy = String(inFlight);
  try {
    const r = await api("POST", path, body);
    if (r.bringup) info = r.bringup;
    render();
    // the limits may have changed: the positions list marks those now out of reach
    if (path.startsWith("/bringup/limit")) window.dispatchEvent(new Event("armpendant:taught"));
    if (done) say(done(r));
    return true;
  } catch (e) {
    say(`Not done: ${plain(e.message || String(e))}`);
    return false;
  } finally {
    inFlight -= 1;
    $("tab-setup").dataset.busy = String(inFlight);
  }
}

/** Hold to repeat: one nudge at once, then every REPEAT_EVERY_MS after REPEAT_AFTER_MS while
 * the finger stays; never more than one request in flight; a refusal stops the repeat. */
function holdToRepeat(button, action) {
  let timer = null;
  let held = false;
  let busy = false;
  const fire = async () => {
    if (busy) return;
    busy = true;
    const ok = await action();
    busy = false;
    if (!ok) stop();
  };
  const stop = () => {
    held = false;
    button.classList.remove("held");
    clearTimeout(timer);
    timer = null;
  };
  const repeat = () => {
    if (!held) return;
    fire();
    timer = setTimeout(repeat, REPEAT_EVERY_MS);
  };
  button.addEventListener("contextmenu", (e) => e.preventDefault());
  button.addEventListener("pointerdown", (e) => {
    if (e.pointerType === "mouse" && e.button !== 0) return;
    e.preventDefault();
    if (button.hasPointerCapture(e.pointerId)) button.releasePointerCapture(e.pointerId);
    held = true;
    button.classList.add("held");
    fire();
    timer = setTimeout(repeat, REPEAT_AFTER_MS);
  });
  for (const ev of ["pointerup", "pointercancel", "pointerleave"]) {
    button.addEventListener(ev, stop);
  }
  button.addEventListener("click", (e) => { if (e.detail === 0) fire(); }); // keyboard
  document.addEventListener("visibilitychange", stop);
}

function init() {
  if (!$("tab-setup")) return;
  document.querySelector('[data-tab="setup"]').addEventListener("click", refresh);
  $("setup-channel").addEventListener("change", render);
  $("limit-joint").addEventListener("change", render);
  $("btn-trim-begin").addEventListener("click", () => send(
    "/bringup/begin", { channel: channel() },
    () => "Moving to the reference pose (the ghost): nudge until the real joint matches it."));
  $("btn-trim-done").addEventListener("click", () => send(
    "/bringup/finish", {}, () => "Trims saved in the arm and beside the pendant's data."));
  for (const b of document.querySelectorAll("[data-trim]")) {
    holdToRepeat(b, () => send("/bringup/trim", { channel: channel(), step: Number(b.dataset.trim) },
      (r) => `Trim of servo ${r.channel}: ${r.trim_us} µs (saved)`));
  }
  for (const b of document.querySelectorAll("[data-back]")) {
    holdToRepeat(b, () => send("/jog", {
      mode: "joint", axis: joint(), direction: Number(b.dataset.back), step: BACK_OFF_DEG,
    }, () => `Joint ${joint()} stepped ${BACK_OFF_DEG}° ${Number(b.dataset.back) > 0 ? "up" : "down"}`));
  }
  const limit = (end) => () => send("/bringup/limit", { joint: joint(), end },
    (r) => `Joint ${r.joint} limits now ${fmt(r.limits[0])} … ${fmt(r.limits[1])}° (saved)`);
  $("btn-limit-min").addEventListener("click", limit("min"));
  $("btn-limit-max").addEventListener("click", limit("max"));
  $("btn-limit-reset").addEventListener("click", () => send("/bringup/limit/reset",
    { joint: joint() }, (r) => `Joint ${r.joint} back to the robot file's limits`));
  const grip = (which) => () => send("/bringup/gripper", { which },
    (r) => `Gripper ${which}: ${fmt(r[which])}° (saved)`);
  $("btn-grip-cap-open").addEventListener("click", grip("open"));
  $("btn-grip-cap-closed").addEventListener("click", grip("closed"));
  refresh();
}

init();
