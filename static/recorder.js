// Record a path while jogging (issue 15 item 3): the arm's joint stream (the server's state
// frames, 50 a second) from "Record path" to "Stop", trimmed of the still parts at both ends,
// becomes a "path" step, replayed with its own timing at the speed chosen here (25..200 % of
// the recorded speed, the override not applied; the server slows it where a servo's cap needs
// it). The recording is its own thing (issue 27 item 3) until the person puts it somewhere:
// a new program they name, or a step of the open program where its insert mark says; or
// discards it. Switching programs or tabs leaves it as it is.

import { askForm } from "./dialog.js";

const MAX_SAMPLES = 30000; // the server's limit: 10 minutes at 50 Hz
const STILL_DEG = 0.05;

const $ = (id) => document.getElementById(id);

/** [[t, joints]...] -> the part where the arm moves, with one still sample at each end. */
export function trimStill(samples) {
  const moved = (a, b) => a.some((v, i) => Math.abs(v - b[i]) > STILL_DEG);
  if (samples.length < 2) return [];
  const first = samples[0][1], last = samples[samples.length - 1][1];
  let i = samples.findIndex(([, q]) => moved(q, first));
  if (i < 0) return [];
  let j = samples.length - 1;
  while (j > i && !moved(samples[j][1], last)) j -= 1;
  return samples.slice(Math.max(0, i - 1), Math.min(samples.length, j + 2));
}

export class Recorder {
  constructor({ link, addStep, saveAsNew, info, notify }) {
    this.link = link;
    this.addStep = addStep;
    this.saveAsNew = saveAsNew;
    this.kept = null; // the last recording, not yet put anywhere
    this.info = info;
    this.notify = notify;
    this.samples = null;
    this.onState = (ev) => this._take(ev.detail);
    $("btn-record").addEventListener("click", () => (this.samples ? this.stop() : this.start()));
    $("btn-rec-new").addEventListener("click", async () => {
      if (!this.kept) return;
      const name = await this.saveAsNew([this._step()], "recorded path");
      if (name) this._keep(null);
    });
    $("btn-rec-insert").addEventListener("click", () => {
      if (!this.kept) return;
      const where = this.addStep(this._step());
      this._keep(null);
      this.info(`the recording is now ${where}: save the program to keep it`, true);
    });
    $("btn-rec-discard").addEventListener("click", () => {
      this._keep(null);
      this.info("recording discarded", true);
    });
    $("record-speed").addEventListener("change", () => this._show());
  }

  /** The recording as a path step, at the replay speed chosen now. */
  _step() {
    const speed = Number($("record-speed").value);
    return {
      type: "path", t: this.kept.t, joints: this.kept.joints,
      speed_percent: Number.isFinite(speed) ? Math.min(200, Math.max(25, speed)) : 100,
    };
  }

  _keep(rec) {
    this.kept = rec;
    this._show();
  }

  _show() {
    $("recording").hidden = !this.kept;
    if (!this.kept) return;
    const secs = this.kept.t[this.kept.t.length - 1];
    const s = this._step();
    $("recording-text").textContent = `Recording: ${secs.toFixed(1)} s, ${s.t.length} samples,` +
      ` replays at ${s.speed_percent} % of its speed. Put it in a program, or discard it.`;
  }

  async start() {
    if (this.kept) {
      const go = await askForm({
        title: "Record a new path?",
        text: "The last recording is not in a program yet: recording again discards it.",
        fields: [], read: () => true, ok: "Discard it and record",
      });
      if (!go) return;
      this._keep(null);
    }
    this.samples = [];
    this.link.addEventListener("state", this.onState);
    $("btn-record").classList.add("recording");
    $("btn-record").setAttribute("aria-pressed", "true");
    document.body.dataset.recording = "1";
    this._label();
  }

  _take(s) {
    if (!s || !Array.isArray(s.joints) || typeof s.time !== "number") return;
    const prev = this.samples[this.samples.length - 1];
    if (prev && s.time <= prev[0]) return; // one sample per frame, in order
    this.samples.push([s.time, s.joints.slice(0, 5)]);
    if (this.samples.length >= MAX_SAMPLES) this.stop();
    else if (this.samples.length % 10 === 0) this._label();
  }

  _label() {
    const n = this.samples ? this.samples.length : 0;
    const secs = n > 1 ? this.samples[n - 1][0] - this.samples[0][0] : 0;
    $("btn-record").textContent = this.samples ? `■ Stop recording (${secs.toFixed(1)} s)`
      : "● Record path";
  }

  stop() {
    this.link.removeEventListener("state", this.onState);
    const kept = trimStill(this.samples || []);
    this.samples = null;
    $("btn-record").classList.remove("recording");
    $("btn-record").setAttribute("aria-pressed", "false");
    delete document.body.dataset.recording;
    this._label();
    if (kept.length < 2) {
      this.notify(new Error("nothing recorded: jog the arm while recording, then Stop"));
      return;
    }
    const t0 = kept[0][0];
    const t = [], joints = [];
    for (const [ts, q] of kept) { // to the millisecond, each later than the one before
      const rel = Math.round((ts - t0) * 1000) / 1000;
      if (t.length && rel <= t[t.length - 1]) continue;
      t.push(rel);
      joints.push(q.map((v) => Math.round(v * 1000) / 1000));
    }
    this._keep({ t, joints });
    this.info(`recorded a ${t[t.length - 1].toFixed(1)} s path: save it as a new program, ` +
      "or insert it into the open program", true);
  }
}
