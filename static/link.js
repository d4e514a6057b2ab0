// Page side of the pendant WebSocket: talks to the jogsocket.js worker.

import { identity, token, wsUrl } from "./api.js";

const ALIVE_MS = 100;

export class PendantLink extends EventTarget {
  constructor() {
    super();
    this.worker = new Worker("jogsocket.js");
    this.socketState = "connecting";
    this.jogging = false;
    this.aliveTimer = null;
    this.refSeq = 1;
    this.worker.onmessage = (ev) => this._onWorker(ev.data);
    const hello = { type: "hello", client_id: identity.id, name: identity.name };
    if (token) hello.token = token;
    this.worker.postMessage({ cmd: "open", url: wsUrl(), hello });
  }

  _emit(type, detail) { this.dispatchEvent(new CustomEvent(type, { detail })); }

  _onWorker(m) {
    if (m.kind === "msg") {
      this._emit(m.data.type, m.data);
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
    if (active && !this.aliveTimer) {
      this.aliveTimer = setInterval(() => this.worker.postMessage({ cmd: "alive" }), ALIVE_MS);
    } else if (!active && this.aliveTimer) {
      clearInterval(this.aliveTimer);
      this.aliveTimer = null;
    }
  }

  /** Start a continuous jog; the worker heartbeats until jogStop. Returns the message id. */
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
