// The speed slider: what the person sets is never overwritten under their finger, and the
// value they leave it at is the one the server ends up with.
//
// The 50 Hz state redraws everything else; the slider takes the server's value only while
// nobody is touching it and no value of ours is still on its way (or not yet echoed back).

import { api } from "./api.js";

const QUIET_MS = 1500; // after the last key or drag, the server's value may show again

export class SpeedControl {
  constructor({ input, output, notify }) {
    this.input = input;
    this.output = output;
    this.notify = notify;
    this.pointerDown = false;
    this.lastTouch = -Infinity;
    this.wanted = null; // the value the person set, until the server shows it
    this.inFlight = false;
    this.dirty = false;
    this.server = null;
    this.sentAt = -Infinity;
    const touch = () => { this.lastTouch = performance.now(); };
    input.addEventListener("pointerdown", () => { this.pointerDown = true; touch(); });
    for (const ev of ["pointerup", "pointercancel", "lostpointercapture"]) {
      input.addEventListener(ev, () => { this.pointerDown = false; touch(); });
    }
    input.addEventListener("keydown", touch);
    input.addEventListener("input", () => this._set());
    input.addEventListener("change", () => this._set());
  }

  _busy() {
    return this.pointerDown || performance.now() - this.lastTouch < QUIET_MS;
  }

  _set() {
    this.lastTouch = performance.now();
    this.wanted = Number(this.input.value);
    this.output.textContent = String(this.wanted);
    this._send();
  }

  /** One request at a time; a newer value waits for it and is sent next (the latest wins). */
  async _send() {
    if (this.inFlight) { this.dirty = true; return; }
    this.inFlight = true;
    this.dirty = false;
    const value = this.wanted;
    try {
      await api("PUT", "/speed", { percent: value });
      this.sentAt = performance.now();
    } catch (e) {
      this.notify(e);
      this.wanted = null; // refused: the slider goes back to what the arm really uses
    } finally {
      this.inFlight = false;
    }
    if (this.dirty && this.wanted !== null) this._send();
  }

  /** The server's speed from the live state. */
  update(percent) {
    this.server = percent;
    if (this.wanted !== null && percent === this.wanted && !this.inFlight && !this.dirty) {
      this.wanted = null; // echoed back: the server has it
    } else if (this.wanted !== null && !this.inFlight && !this.dirty && !this._busy()
               && performance.now() - this.sentAt > QUIET_MS) {
      this.wanted = null; // someone else set it since: show what the arm uses
    }
    if (this.wanted !== null || this._busy()) return;
    if (typeof percent !== "number") return;
    if (Number(this.input.value) !== percent) this.input.value = String(percent);
    this.output.textContent = String(percent);
  }
}
