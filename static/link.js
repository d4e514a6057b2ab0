// Page side of the pendant WebSocket: talks to the jogsocket.js worker.

import { identity, token, wsUrl } from "./api.js";

// The heartbeat period: each main-thread tick sends one heartbeat (through the worker's
// socket). The server's deadman (500 ms by default) stops a jog whose page stops ticking.
const HEARTBEAT_MS = 100;

export class PendantLink extends EventTarget {
  constructor() {
    super();
    this.worker = new Worker("jogsocket.js");
    this.socketState = "connecting";
    this.jogging = false;
    this.beatTimer = null;
    this.refSeq = 1;
    this.worker.onmessage = (ev) => this._onWorker(ev.data);
    const hello = { type: "hello", client_id: identity.id, name: identity.name };
    if (token) hello.token = token;
    this.worker.postMessage({ cmd: "open", url: wsUrl(), hello });
  }

  _emit(type, detail) { this.dispatchEvent(new CustomEvent(type, { detail })); }

  _onWorker(m) {
    if (m.kind === "msg") {
      const d = m.data;
      if (this.jogging && d.type === "event" && d.event === "deadman" && d.tag === identity.tag) {
        // the server stopped our jog: it heard no heartbeat for its deadman time
        this._setJogging(false);
        this.worker.postMessage({ cmd: "jog_stop", reason: "deadman" });
      }
      this._emit(d.type, d);
    } else if (m.kind === "socket") {
      this.socketState = m.state;
      this._emit("socket", m);
    } else if (m.kind === "jog") {
      this._setJogging(m.active);
      if (!m.active) this._emit("jogended", m);
    } else if (m.kind === "stats") {
      this._emit("stats", m);
    } else if (m.kind === "unsent") {
      this._emit("unsent", m);
    }
  }

  _setJogging(active) {
    this.jogging = active;
    if (active && !this.beatTimer) {
      this.beatTimer = setInterval(() => this.worker.postMessage({ cmd: "beat" }), HEARTBEAT_MS);
    } else if (!active && this.beatTimer) {
      clearInterval(this.beatTimer);
      this.beatTimer = null;
    }
  }

  /** Start a continuous jog; this thread's ticks heartbeat it until jogStop. Returns the message id. */
  jogStart(spec) {
    const ref = `jog-${this.refSeq++}`;
    this._setJogging(true);
    this.worker.postMessage({ cmd: "jog_start", spec, ref });
    return ref;
  }

  /** A running jog's speed share (0..1), sent with the next heartbeat (a gamepad stick). */
  jogScale(scale) { this.worker.postMessage({ cmd: "jog_scale", scale }); }

  jogStop(reason) {
    this._setJogging(false);
    this.worker.postMessage({ cmd: "jog_stop", reason });
  }

  send(msg) { this.worker.postMessage({ cmd: "send", msg }); }

  /** This device's new name: sent in the hello of every later (re)connection. */
  setName(name) { this.worker.postMessage({ cmd: "name", name }); }

  stats() {
    return new Promise((resolve) => {
      const h = (ev) => { this.removeEventListener("stats", h); resolve(ev.detail); };
      this.addEventListener("stats", h);
      this.worker.postMessage({ cmd: "stats" });
    });
  }

  resetStats() { this.worker.postMessage({ cmd: "reset_stats" }); }
}
