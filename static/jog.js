// Press-and-hold and step jogging for joints and the TCP, by touch, mouse and keyboard.
// A hold jog stops on release, pointer leaving the button, tab hidden/blurred, socket loss.

import { api } from "./api.js";

const CART_AXES = [
  { axis: "x", label: "X", unit: "mm" }, { axis: "y", label: "Y", unit: "mm" },
  { axis: "z", label: "Z", unit: "mm" },
  { axis: "pitch", label: "Tool pitch", short: "Pitch", long: "tool", unit: "°" },
];
const MAX_STEP = 100; // the server's largest step, deg or mm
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
        let r;
        for (let attempt = 0; ; attempt++) {
          try {
            r = await api("POST", "/jog", spec);
            break;
          } catch (e) {
            // the arm is still finishing a move (a step of ours or a stop's ramp): wait for it
            if (e.code === "busy" && attempt < 3) { await this._idle(0, 5000); continue; }
            this.notify(e);
            this.steps = [];
            return;
          }
        }
        await this._idle(1000 * ((r && r.duration) || 0), 5000 + 1000 * ((r && r.duration) || 0));
      }
    } finally {
      this.stepping = false;
    }
  }

  /** Resolves at the first state, at least `minMs` from now, where the arm is not moving
   * (or after `maxMs`). */
  _idle(minMs, maxMs) {
    return new Promise((resolve) => {
      const w = { after: performance.now() + minMs, resolve };
      w.timer = setTimeout(() => this._wake(w), maxMs);
      this.idleWaiters.push(w);
    });
  }

  _wake(w) {
    clearTimeout(w.timer);
    this.idleWaiters = this.idleWaiters.filter((x) => x !== w);
    w.resolve();
  }

  stop(reason) {
    this.steps = [];
    if (!this.held) return;
    this.held.button.classList.remove("held");
    this.held = null;
    this.link.jogStop(reason);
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
    if (state.mode !== "jogging" && state.mode !== "moving") {
      const now = performance.now();
      for (const w of this.idleWaiters.filter((x) => now >= x.after)) this._wake(w);
    }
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
