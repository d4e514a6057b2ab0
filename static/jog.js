// Press-and-hold and step jogging for joints and the TCP, by touch, mouse and keyboard.
// A hold jog stops on release, pointer leaving the button, tab hidden/blurred, socket loss.

import { api } from "./api.js";
import { describe } from "./messages.js";

const CART_AXES = [
  { axis: "x", label: "X", unit: "mm" }, { axis: "y", label: "Y", unit: "mm" },
  { axis: "z", label: "Z", unit: "mm" },
  { axis: "pitch", label: "Tool pitch", short: "Pitch", long: "tool", unit: "°" },
];
const MAX_STEP = 100; // the server's largest step, deg or mm
// the jog ends the page makes on its own, in words (a release or another button says nothing)
const SAYS_WHY = {
  "tab hidden": "the page was hidden (another app or tab came in front); press again to jog",
  "window lost focus": "the window lost focus; press again to jog",
  "page hidden": "the page was closed or left",
  "page frozen": "the browser froze this page; press again to jog",
  "tab change": "you left the Jog tab",
  "mode change": "the jog mode changed; press again to jog",
  "frame change": "the frame changed; press again to jog",
};
const STEP_WAIT_MS = 15000;
const OWN_WORDS = ["not_confirmed", "not_in_control", "estop_latched", "link_down", "network"]; // how long a step waits for the arm to finish the one before
const KEYS = [["KeyQ", "KeyA"], ["KeyW", "KeyS"], ["KeyE", "KeyD"], ["KeyR", "KeyF"],
  ["KeyT", "KeyG"]];

export class Jogger {
  constructor({ link, notify, container, jointNames }) {
    this.link = link;
    this.notify = notify;
    this.container = container;
    this.jointNames = jointNames;
    this.space = "joint";
    this.frame = "base";
    this.mode = "hold";
    this.stepSize = 5;
    this.held = null; // {button, pointerId|key, ref}
    this.steps = []; // step taps not yet sent
    this.stepping = false;
    this.idleWaiters = [];
    this.outputs = [];
    this._build();
    this._bindGlobal();
  }

  setSpace(space) { this.space = space; this.stop("mode change"); this._build(); }
  setFrame(frame) { this.frame = frame; this.stop("frame change"); }
  setMode(mode) { this.mode = mode; this.stop("mode change"); }
  setStepSize(v) { this.stepSize = v; }

  _axes() {
    if (this.space === "joint") {
      return this.jointNames.map((n, i) => ({
        axis: i + 1, label: `J${i + 1} ${n}`, short: `J${i + 1}`, long: n, unit: "°",
      }));
    }
    return CART_AXES;
  }

  _build() {
    this.container.replaceChildren();
    this.outputs = [];
    this._axes().forEach((a, i) => {
      const row = document.createElement("div");
      row.className = "jog-row";
      const name = document.createElement("span");
      name.className = "name";
      if (a.short) name.append(Object.assign(document.createElement("b"), { textContent: a.short }),
        a.long);
      else name.textContent = a.label;
      const minus = this._button(a.axis, -1, `${a.label} minus`);
      const out = document.createElement("output");
      out.id = `jog-val-${i}`;
      out.textContent = "–";
      const plus = this._button(a.axis, 1, `${a.label} plus`);
      row.append(name, minus, out, plus);
      this.container.append(row);
      this.outputs.push({ out, unit: a.unit, idx: i });
    });
  }

  _button(axis, direction, label) {
    const b = document.createElement("button");
    b.className = "jog-btn";
    b.type = "button";
    b.textContent = direction > 0 ? "+" : "−";
    b.setAttribute("aria-label", label);
    b.dataset.axis = String(axis);
    b.dataset.dir = String(direction);
    b.addEventListener("contextmenu", (e) => e.preventDefault());
    b.addEventListener("pointerdown", (e) => {
      if (e.pointerType === "mouse" && e.button !== 0) return;
      e.preventDefault();
      // Touch pointers are captured implicitly; release so sliding off fires pointerleave.
      if (b.hasPointerCapture(e.pointerId)) b.releasePointerCapture(e.pointerId);
      this.press(b, { pointerId: e.pointerId });
    });
    const end = (why) => (e) => {
      if (this.held && this.held.button === b && this.held.pointerId === e.pointerId) {
        this.stop(why);
      }
    };
    b.addEventListener("pointerup", end("released"));
    b.addEventListener("pointercancel", end("cancelled"));
    b.addEventListener("pointerleave", end("pointer left the button"));
    return b;
  }

  spec(button, step) {
    const axisRaw = button.dataset.axis;
    const direction = Number(button.dataset.dir);
    if (this.space === "joint") {
      return { mode: "joint", axis: Number(axisRaw), direction, step };
    }
    return { mode: "cartesian", frame: this.frame, axis: axisRaw, direction, step };
  }

  press(button, who) {
    if (this.mode === "step") {
      button.classList.add("held");
      setTimeout(() => button.classList.remove("held"), 150);
      this._queueStep(this.spec(button, this.stepSize));
      return;
    }
    if (this.held) this.stop("another button");
    button.classList.add("held");
    const ref = this.link.jogStart(this.spec(button, null));
    this.held = { button, ref, ...who };
  }

  /** N taps move N steps: taps during a step wait for it; taps of the same axis and
   * direction add up into one step (at most MAX_STEP). */
  _queueStep(spec) {
    const last = this.steps[this.steps.length - 1];
    const same = last && last.mode === spec.mode && last.axis === spec.axis &&
      last.direction === spec.direction && last.frame === spec.frame;
    if (same && last.step + spec.step <= MAX_STEP) last.step += spec.step;
    else this.steps.push({ ...spec });
    if (!this.stepping) this._drainSteps();
  }

  async _drainSteps() {
    this.stepping = true;
    try {
      while (this.steps.length) {
        const spec = this.steps.shift();
        const r = await this._sendStep(spec);
        if (!r) return;
        await this._stepDone(r);
      }
    } finally {
      this.stepping = false;
    }
  }

  /** POST one step. While the arm is still finishing a move (a step of ours, a stop's ramp)
   * the server refuses it as busy: ask the server (not the streamed states, which a busy
   * page reads late) until the arm is idle, and send it again, for up to STEP_WAIT_MS.
   * A step not made is said, with why: a tap the page took never vanishes silently. */
  async _sendStep(spec) {
    const until = performance.now() + STEP_WAIT_MS;
    for (;;) {
      try {
        return await api("POST", "/jog", spec);
      } catch (e) {
        if (e.code === "busy" && (await this._serverIdle(until))) continue;
        if (OWN_WORDS.includes(e.code)) {
          // a cause the page knows (not confirmed, not in control, E-stop, no link): its own
          // words, and the message goes when the cause does
          this.steps = [];
          this.notify(e);
        } else {
          this._dropSteps([spec, ...this.steps], describe(e).text); // busy, a limit, ...
        }
        return null;
      }
    }
  }

  async _serverIdle(until) {
    while (performance.now() < until) {
      // a busy with the arm idle (its last report moved the pose while the step was planned):
      // a moment for the arm to settle, then again
      await new Promise((ok) => setTimeout(ok, 50));
      let s;
      try { s = await api("GET", "/state"); } catch { return false; }
      if (s.mode === "idle") return true;
      if (s.mode !== "moving" && s.mode !== "jogging") return false; // a program, a stop
    }
    return false;
  }

  /** Resolves at the first streamed state the server made after the step's start plus its
   * duration that shows the arm still (server stamps: a late-read old frame cannot end it
   * early), or after a few seconds more (the next step's POST then waits if need be). */
  _stepDone(r) {
    const st = (r && r.state) || {};
    const seq = st.seq || 0;
    const end = (st.time || 0) + ((r && r.duration) || 0);
    return this._until((s) => s.seq > seq && s.time >= end &&
      s.mode !== "jogging" && s.mode !== "moving", 5000 + 1000 * ((r && r.duration) || 0));
  }

  _until(pred, maxMs) {
    return new Promise((resolve) => {
      const w = { pred, resolve };
      w.timer = setTimeout(() => this._wake(w), maxMs);
      this.idleWaiters.push(w);
    });
  }

  _wake(w) {
    clearTimeout(w.timer);
    this.idleWaiters = this.idleWaiters.filter((x) => x !== w);
    w.resolve();
  }

  _dropSteps(specs, why) {
    this.steps = [];
    if (!specs.length) return;
    const unit = (sp) => (sp.mode === "joint" || sp.axis === "pitch" ? "°" : " mm");
    const what = specs.map((sp) => `${sp.direction > 0 ? "+" : "−"}${sp.step}${unit(sp)}`).join(", ");
    this.notify({ code: "step_not_made", message: `step ${what} not made: ${why}` });
  }

  stop(reason) {
    if (this.steps.length) this._dropSteps(this.steps, reason);
    if (!this.held) return;
    this.held.button.classList.remove("held");
    this.held = null;
    this.link.jogStop(reason);
    // a jog the person did not end themselves: say what ended it
    const why = SAYS_WHY[reason];
    if (!why) return;
    const say = () => this.notify({ code: "jog_ended", message: `jog stopped: ${why}` });
    if (!document.hidden) { say(); return; }
    const back = () => {  // said when the person can see it again
      if (document.hidden) return;
      document.removeEventListener("visibilitychange", back);
      say();
    };
    document.addEventListener("visibilitychange", back);
  }

  /** The server refused our jog_start (error with our ref) or the worker ended it. */
  ended(ref) {
    if (this.held && (ref === undefined || this.held.ref === ref)) {
      this.held.button.classList.remove("held");
      this.held = null;
    }
  }

  isHeldRef(ref) { return this.held && this.held.ref === ref; }

  _bindGlobal() {
    document.addEventListener("visibilitychange", () => {
      if (document.hidden) this.stop("tab hidden");
    });
    window.addEventListener("blur", () => this.stop("window lost focus"));
    window.addEventListener("pagehide", () => this.stop("page hidden"));
    document.addEventListener("freeze", () => this.stop("page frozen"));
  }

  /** Hold-to-jog keys; returns true when the key was a jog key. */
  key(e, down) {
    const t = e.target;
    if (t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA")) {
      return false;
    }
    const idx = KEYS.findIndex((pair) => pair.includes(e.code));
    if (idx < 0) return false;
    const rows = this.container.querySelectorAll(".jog-row");
    if (idx >= rows.length) return false;
    e.preventDefault();
    const dirIdx = KEYS[idx].indexOf(e.code); // 0 = plus, 1 = minus
    const button = rows[idx].querySelectorAll(".jog-btn")[dirIdx === 0 ? 1 : 0];
    if (down) {
      if (!e.repeat) this.press(button, { key: e.code });
    } else if (this.held && this.held.key === e.code) {
      this.stop("key released");
    }
    return true;
  }

  /** Show the live value next to each axis. */
  update(state) {
    for (const w of this.idleWaiters.filter((x) => x.pred(state))) this._wake(w);
    const tcp = state.tcp || {};
    for (const o of this.outputs) {
      let v;
      if (this.space === "joint") v = state.joints && state.joints[o.idx];
      else if (o.idx < 3) v = tcp.position && tcp.position[o.idx];
      else v = typeof tcp.pitch === "number" ? tcp.pitch : undefined; // tool pitch, not YPR
      o.out.textContent = typeof v === "number" ? `${v.toFixed(1)}${o.unit}` : "–";
    }
  }
}
