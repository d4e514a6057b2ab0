// Taught positions and programs: list, save, go to, rename, delete, reorder; edit and play.

import { api } from "./api.js";
import { editStep, renderStepForms, stepText } from "./steps.js";
import { askForm, textField } from "./dialog.js";
import { icon } from "./icons.js";

const $ = (id) => document.getElementById(id);
const listOf = (r, key) => (Array.isArray(r) ? r : (r && r[key]) || []);

function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  Object.assign(e, props);
  e.append(...children);
  return e;
}

function btn(text, title, onClick, cls = "") {
  const b = el("button", { type: "button", textContent: text, title, className: cls });
  b.setAttribute("aria-label", title);
  b.addEventListener("click", onClick);
  return b;
}

/** A word under a symbol or icon, shown on touch screens (no hover to show the title). */
function touchLabel(b, short) {
  b.classList.add("has-touch-label");
  b.append(el("span", { className: "touch-label", textContent: short }));
  return b;
}

/** A button showing an SVG icon shipped with the page; `title` is its accessible name,
 * `short` the word shown under it on a touch screen. */
function iconBtn(name, title, onClick, cls = "", short = title.split(" ")[0]) {
  const b = btn("", title, onClick, `icon-btn ${cls}`.trim());
  b.append(icon(name));
  return touchLabel(b, short);
}

/** A symbol button (⤵ ↑ ↓ ✕) with its word on touch screens. */
function symBtn(text, title, short, onClick, cls = "") {
  const b = btn("", title, onClick, `icon-btn ${cls}`.trim());
  b.append(el("span", { className: "sym", textContent: text }));
  return touchLabel(b, short);
}

export class Teach {
  constructor({ notify, info, currentState }) {
    this.notify = notify;
    this.currentState = currentState;
    this.info = info;
    this.positions = [];
    this.programs = [];
    this.draft = { id: null, name: "", loops: 1, steps: [] };
    this._bind();
  }

  async _do(fn, okText) {
    try {
      const r = await fn();
      if (okText) this.info(okText, true);
      return r;
    } catch (e) {
      this.notify(e);
      return undefined;
    }
  }

  _bind() {
    $("form-save-pos").addEventListener("submit", async (e) => {
      e.preventDefault();
      const name = $("pos-name").value.trim();
      if (!name) return;
      const r = await this._do(() => api("POST", "/positions", { name }), `saved "${name}"`);
      if (r !== undefined) $("pos-name").value = "";
      this.refresh();
    });
    $("prog-select").addEventListener("change", () => this.openProgram($("prog-select").value));
    $("btn-prog-new").addEventListener("click", () => this.openProgram(""));
    $("btn-prog-copy").addEventListener("click", () => this.duplicateProgram());
    $("btn-prog-delete").addEventListener("click", async () => {
      if (this.draft.id == null || !confirm(`Delete program "${this.draft.name}"?`)) return;
      const saved = await this._do(() => api("GET", `/programs/${this.draft.id}`));
      const r = await this._do(() => api("DELETE", `/programs/${this.draft.id}`));
      this.draft = { id: null, name: "", loops: 1, steps: [] };
      this.refresh();
      if (r !== undefined && saved) {
        this._offerUndo(`deleted program "${saved.name}"`, async () => {
          const back = await api("POST", "/programs",
            { name: saved.name, loops: saved.loops, steps: saved.steps });
          await this.refresh();
          if (back && back.id != null) this._selectProgram(String(back.id));
        });
      }
    });
    $("btn-undo").addEventListener("click", async () => {
      const undo = this.undo;
      this._hideUndo();
      if (undo) await this._do(undo.restore, `restored: ${undo.what.replace(/^deleted /, "")}`);
    });
    renderStepForms($("step-forms"), {
      positions: () => this.positions,
      add: (step) => this._addStep(step),
      notify: (e) => this.notify(e),
    });
    $("prog-forever").addEventListener("change", () => this._showLoops());
    $("btn-insert-start").addEventListener("click", () => this._insertAfter(-1));
    $("btn-prog-save").addEventListener("click", () => this.saveProgram());
    $("btn-play").addEventListener("click", () => this.play());
    $("btn-pause").addEventListener("click", () => this._pauseResume());
    $("btn-step").addEventListener("click", () => this._stepOnce());
    $("btn-prog-stop").addEventListener("click", () =>
      this._do(() => api("POST", "/program/stop", {})));
  }

  async refresh() {
    const [pos, progs, robot] = await Promise.all([
      this._do(() => api("GET", "/positions")),
      this._do(() => api("GET", "/programs")),
      this._do(() => api("GET", "/robot")),
    ]);
    if (robot && Array.isArray(robot.joints)) this.limits = robot.joints;
    if (pos !== undefined) this.positions = listOf(pos, "positions");
    if (progs !== undefined) this.programs = listOf(progs, "programs");
    this._renderPositions();
    this._renderPrograms();
  }

  _renderPositions() {
    const list = $("pos-list");
    list.replaceChildren();
    if (!this.positions.length) {
      list.append(el("li", { className: "empty", textContent: "no positions yet" }));
    }
    this.positions.forEach((p, i) => {
      const label = el("span", { className: "label", textContent: p.name });
      label.title = p.joints.map((j) => j.toFixed(1)).join(", ") +
        (typeof p.gripper === "number" ? `; gripper ${p.gripper}°` : "");
      const out = this._outOfLimits(p);
      if (out) {
        label.append(el("small", { className: "out-of-limits", textContent: ` outside the limits: ${out}` }));
      }
      const li = el("li", {}, label,
        btn("Go", `Go to ${p.name}`, () =>
          this._do(() => api("POST", `/positions/${p.id}/goto`, {}), `moving to "${p.name}"`),
        "go"),
        iconBtn("pencil", `Rename ${p.name}`, () => this._rename(p)),
        iconBtn("target", `Re-teach ${p.name} here`, () => this._reteach(p)),
        iconBtn("grip", `Gripper angle of ${p.name}`, () => this._gripper(p), "", "Grip"),
        iconBtn("up", `Move ${p.name} up`, () => this._move(i, -1), "", "Up"),
        iconBtn("down", `Move ${p.name} down`, () => this._move(i, 1), "", "Down"),
        iconBtn("trash", `Delete ${p.name}`, () => this._delete(p), "warn"));
      li.dataset.id = p.id;
      if (out) li.classList.add("unreachable");
      list.append(li);
    });
    const sel = $("step-pos");
    sel.replaceChildren(...this.positions.map((p) => el("option", { value: p.id, textContent: p.name })));
  }

  /** Which joints of ``p`` the arm's limits (narrowed by the bring-up) no longer reach. */
  _outOfLimits(p) {
    const lim = this.limits || [];
    const bad = [];
    p.joints.forEach((v, i) => {
      const j = lim[i];
      if (!j) return;
      if (v < j.min_deg - 1e-6) bad.push(`J${i + 1} ${v.toFixed(1)}° < ${j.min_deg}°`);
      else if (v > j.max_deg + 1e-6) bad.push(`J${i + 1} ${v.toFixed(1)}° > ${j.max_deg}°`);
    });
    return bad.join(", ");
  }

  async _rename(p) {
    const name = prompt(`New name for "${p.name}"`, p.name);
    if (!name || name.trim() === p.name) return;
    await this._do(() => api("PATCH", `/positions/${p.id}`, { name: name.trim() }), "renamed");
    this.refresh();
  }

  /** The position becomes the arm's current pose (joints and gripper), name and place kept. */
  async _reteach(p) {
    const s = this.currentState && this.currentState();
    if (!s || !Array.isArray(s.joints)) { this.notify(new Error("no live pose to teach")); return; }
    if (!confirm(`Set "${p.name}" to where the arm is now?`)) return;
    const body = { joints: s.joints.map((v) => Math.round(v * 1000) / 1000) };
    if (typeof s.gripper === "number") body.gripper = Math.round(s.gripper * 10) / 10;
    await this._do(() => api("PATCH", `/positions/${p.id}`, body), `"${p.name}" re-taught here`);
    this.refresh();
  }

  /** The gripper angle the position holds (the arm opens or closes to it when it goes). */
  async _gripper(p) {
    const now = typeof p.gripper === "number" ? String(p.gripper) : "";
    const text = prompt(`Gripper angle for "${p.name}" (degrees)`, now);
    if (text === null || text.trim() === "" || text.trim() === now) return;
    const angle = Number(text.trim().replace(",", "."));
    if (!Number.isFinite(angle)) {
      this.notify(new Error(`"${text}" is not an angle: type a number of degrees`));
      return;
    }
    await this._do(() => api("PATCH", `/positions/${p.id}`, { gripper: angle }),
      `"${p.name}": gripper ${angle}°`);
    this.refresh();
  }

  async _move(i, delta) {
    const j = i + delta;
    if (j < 0 || j >= this.positions.length) return;
    const ids = this.positions.map((p) => p.id);
    [ids[i], ids[j]] = [ids[j], ids[i]];
    await this._do(() => api("POST", "/positions/reorder", { ids }));
    this.refresh();
  }

  async _delete(p) {
    if (!confirm(`Delete position "${p.name}"?`)) return;
    const at = this.positions.findIndex((x) => x.id === p.id);
    const r = await this._do(() => api("DELETE", `/positions/${p.id}`));
    await this.refresh();
    if (r === undefined) return;
    this._offerUndo(`deleted "${p.name}"`, async () => {
      const body = { name: p.name, joints: p.joints };
      if (typeof p.gripper === "number") body.gripper = p.gripper;
      const back = await api("POST", "/positions", body);
      const ids = this.positions.map((x) => x.id).filter((id) => id !== back.id);
      ids.splice(Math.max(0, at), 0, back.id); // back in its place in the list
      await api("POST", "/positions/reorder", { ids });
      await this.refresh();
    });
  }

  /** A toast that says what was deleted, with Undo, for 10 s (or until the next one). */
  _offerUndo(what, restore) {
    this.undo = { what, restore };
    $("undo-text").textContent = what;
    $("undo-toast").hidden = false;
    clearTimeout(this.undoTimer);
    this.undoTimer = setTimeout(() => this._hideUndo(), 10000);
  }

  _hideUndo() {
    this.undo = null;
    $("undo-toast").hidden = true;
    clearTimeout(this.undoTimer);
  }

  _renderPrograms() {
    const sel = $("prog-select");
    const opts = [el("option", { value: "", textContent: "— new program —" })];
    for (const p of this.programs) opts.push(el("option", { value: p.id, textContent: p.name }));
    sel.replaceChildren(...opts);
    sel.value = this.draft.id == null ? "" : String(this.draft.id);
    $("prog-name").value = this.draft.name;
    const forever = this.draft.loops === 0;
    $("prog-forever").checked = forever;
    if (!forever) $("prog-loops").value = this.draft.loops;
    this._showLoops();
    this._renderSteps();
  }

  /** The count is meaningless while "repeat until stopped" is ticked: shown disabled. */
  _showLoops() {
    $("prog-loops").disabled = $("prog-forever").checked;
  }

  /** Loops as the API takes them: 0 repeats until stopped. */
  _loops() {
    if ($("prog-forever").checked) return 0;
    return Math.max(1, Math.round(Number($("prog-loops").value)) || 1);
  }

  /** The program as edited here differs from what is saved (a new one: has steps or a name). */
  dirty() {
    const now = { name: $("prog-name").value.trim(), loops: this._loops(), steps: this.draft.steps };
    const saved = this.programs.find((x) => x.id === this.draft.id);
    if (!saved) return now.steps.length > 0 || now.name !== "";
    return JSON.stringify(now) !== JSON.stringify(
      { name: saved.name, loops: saved.loops, steps: saved.steps });
  }

  /** Open another program (or a new one, ""): unsaved changes are not lost silently, the
   * person chooses to save them, discard them or stay. Resolves true when it was opened. */
  async openProgram(value) {
    if (String(value) !== String(this.draft.id ?? "") || value === "") {
      if (this.dirty()) {
        const name = $("prog-name").value.trim() || "the new program";
        const pick = await askForm({
          title: "Unsaved changes",
          text: `"${name}" has changes that are not saved. Save them before leaving it?`,
          fields: [], read: () => "save", ok: "Save", alt: { text: "Discard changes", value: "discard" },
        });
        if (pick === null || (pick === "save" && (await this.saveProgram()) == null)) {
          $("prog-select").value = this.draft.id == null ? "" : String(this.draft.id);
          return false;
        }
      }
    }
    this._selectProgram(value);
    return true;
  }

  _selectProgram(value) {
    const p = this.programs.find((x) => String(x.id) === String(value));
    this.draft = p ? structuredClone(p) : { id: null, name: "", loops: 1, steps: [] };
    this.insertAt = null; // new steps at the end of another program
    this._renderPrograms();
  }

  _stepText(s) {
    return stepText(s, this.positions); // each step type's own words: steps.js
  }

  _renderSteps(current) {
    const list = $("prog-steps");
    list.replaceChildren();
    if (!this.draft.steps.length) {
      list.append(el("li", { className: "empty", textContent: "no steps: add moves below" }));
    }
    this.draft.steps.forEach((s, i) => {
      const li = el("li", {}, el("span", { className: "label", textContent: this._stepText(s) }),
        iconBtn("pencil", `Edit step ${i + 1}`, () => this._editStep(i)),
        symBtn("⤵", `Insert after step ${i + 1}`, "Insert", () => this._insertAfter(i),
          this.insertAt === i + 1 ? "insert-here" : ""),
        symBtn("↑", "Step up", "Up", () => this._moveStep(i, -1)),
        symBtn("↓", "Step down", "Down", () => this._moveStep(i, 1)),
        iconBtn("copy", `Duplicate step ${i + 1}`, () => this._duplicateStep(i), "", "Copy"),
        symBtn("✕", "Remove step", "Remove",
          () => { this.draft.steps.splice(i, 1); this._renderSteps(); }, "warn"));
      if (current === i + 1) li.classList.add("current");
      if (this.insertAt === i + 1) li.classList.add("insert-after");
      list.append(li);
    });
    // where new steps go: the end, the start or after a step (the list's own rows only)
    const at = this.insertAt;
    $("insert-hint").textContent = at == null ? "" : at === 0
      ? "new steps go here, at the start (tap again: at the end)"
      : `new steps go here, after step ${at} (tap ⤵ again: at the end)`;
    $("btn-insert-start").hidden = !this.draft.steps.length;
    $("btn-insert-start").classList.toggle("insert-here", at === 0);
    if (at === 0 && list.firstChild) list.firstChild.classList.add("insert-before");
  }

  async _editStep(i) {
    const changed = await editStep(this.draft.steps[i], this.positions);
    if (changed === null) return;
    if (changed instanceof Error) { this.notify(changed); return; }
    this.draft.steps[i] = changed;
    this._renderSteps();
    this.info(`step ${i + 1} changed: save the program to keep it`, true);
  }

  /** New steps go after step ``i`` (again: back to the end). */
  _insertAfter(i) {
    this.insertAt = this.insertAt === i + 1 ? null : i + 1;
    this._renderSteps();
  }

  _moveStep(i, d) {
    const j = i + d;
    const s = this.draft.steps;
    if (j < 0 || j >= s.length) return;
    [s[i], s[j]] = [s[j], s[i]];
    this._renderSteps();
  }

  /** A copy of step ``i`` right after it (saved with the program). */
  _duplicateStep(i) {
    this.draft.steps.splice(i + 1, 0, structuredClone(this.draft.steps[i]));
    this._renderSteps();
  }

  _addStep(step) {
    if (this.insertAt != null && this.insertAt <= this.draft.steps.length) {
      this.draft.steps.splice(this.insertAt, 0, step);
      this.insertAt += 1; // the next one goes after it
    } else {
      this.draft.steps.push(step);
    }
    this._renderSteps();
  }

  /** A step made elsewhere in the page (a path recorded in the Jog tab) joins the program
   * open here, where new steps go (the insert mark, else the end). */
  addStep(step) {
    this._addStep(step);
    const at = this.draft.steps.indexOf(step) + 1;
    const name = $("prog-name").value.trim() || "the new program";
    return `step ${at} of "${name}"`;
  }

  /** A program of its own for ``steps``, named by the person; opened when nothing unsaved
   * is open here. Resolves to its name, or null. */
  async saveAsNewProgram(steps, suggested) {
    const taken = new Set(this.programs.map((p) => p.name.toLowerCase()));
    let name = suggested;
    for (let n = 2; taken.has(name.toLowerCase()); n += 1) name = `${suggested} ${n}`;
    const input = textField("Program name", name);
    const picked = await askForm({
      title: "Save the recording as a new program",
      fields: [{ label: "Program name", control: input }],
      read: () => input.value.trim() || new Error("give the program a name"),
      ok: "Save",
    });
    if (picked === null) return null;
    const r = await this._do(() => api("POST", "/programs", { name: picked, loops: 1, steps }),
      `saved the recording as program "${picked}"`);
    if (r === undefined) return null;
    await this.refresh();
    if (!this.dirty()) this._selectProgram(String(r.id));
    return picked;
  }

  async saveProgram() {
    const name = $("prog-name").value.trim();
    if (!name) { this.notify(new Error("give the program a name before saving")); return null; }
    const body = { name, loops: this._loops(), steps: this.draft.steps };
    const r = await this._do(() => (this.draft.id == null
      ? api("POST", "/programs", body)
      : api("PUT", `/programs/${this.draft.id}`, body)), `program "${name}" saved`);
    if (r === undefined) return null;
    this.draft = { ...body, id: r.id ?? this.draft.id };
    await this.refresh();
    return this.draft.id;
  }

  /** A copy of the program as edited here, saved as "NAME copy" (or "NAME copy 2", ...),
   * and opened. */
  async duplicateProgram() {
    const base = ($("prog-name").value.trim() || this.draft.name || "program").slice(0, 55);
    const taken = new Set(this.programs.map((p) => p.name.toLowerCase()));
    let name = `${base} copy`;
    for (let n = 2; taken.has(name.toLowerCase()); n += 1) name = `${base} copy ${n}`;
    const body = { name, loops: this._loops(), steps: structuredClone(this.draft.steps) };
    const r = await this._do(() => api("POST", "/programs", body), `saved a copy: "${name}"`);
    if (r === undefined) return;
    await this.refresh();
    this._selectProgram(String(r.id));
  }

  /** One control for one intent: while a program is paused, Play resumes it (and says so
   * on its label); Pause only pauses. */
  async play() {
    const st = this.lastProgram;
    if (st && st.state === "paused") {
      await this._do(() => api("POST", "/program/resume", {}), "program resumed");
      return;
    }
    const id = await this.saveProgram();
    if (id == null) return;
    await this._do(() => api("POST", `/programs/${id}/run`, { loops: this.draft.loops }),
      "program started");
  }

  async _pauseResume() {
    const st = this.lastProgram;
    if (st && st.state === "paused") { this.info("paused: tap ▶ Resume to go on", true); return; }
    await this._do(() => api("POST", "/program/pause", {}));
  }

  async _stepOnce() {
    if (!this.lastProgram) {
      const id = await this.saveProgram();
      if (id == null) return;
      await this._do(() => api("POST", `/programs/${id}/run`, { loops: 1 }));
      await this._do(() => api("POST", "/program/pause", {}));
      return;
    }
    await this._do(() => api("POST", "/program/step", {}));
  }

  /** Live program progress from the state message. */
  update(program) {
    this.lastProgram = program;
    const bar = $("prog-bar");
    const text = $("prog-text");
    const paused = !!program && program.state === "paused";
    $("btn-play").textContent = paused ? "▶ Resume" : "▶ Play";
    $("btn-pause").disabled = paused || !program;
    if (!program) {
      text.textContent = this.doneText || "no program running";
      return;
    }
    // a new run clears the end mark of the last one; a late frame of the run that just
    // ended (it went out before its end) does not
    if (program.started !== this.endedRun) bar.classList.remove("ended-early");
    else return;
    const forever = program.loops === 0; // repeats until stopped: the bar shows this loop
    const loops = forever ? 1 : program.loops || 1;
    const steps = program.steps || 1;
    const loop = program.loop || 1;
    const done = (forever ? 0 : (loop - 1) * steps) + (program.step || 0);
    const pct = Math.max(0, Math.min(100, (100 * done) / (steps * loops)));
    bar.style.width = `${pct}%`;
    const of = forever ? `, loop ${loop} of ∞` : loops > 1 ? `, loop ${loop} of ${loops}` : "";
    text.textContent = `${program.name}: step ${program.step}/${steps}${of} (${program.state})`;
    if (this.draft.id === program.id) this._markCurrent(program.step);
  }

  _markCurrent(step) {
    const items = $("prog-steps").children;
    for (let i = 0; i < items.length; i++) items[i].classList.toggle("current", i + 1 === step);
  }

  /** The run ended: a full bar only when it ran to the end; stopped or failed, the bar
   * stays where it got to, in the warning colour. */
  finished(message, result) {
    const bar = $("prog-bar");
    const complete = !result || result.result === "done";
    this.endedRun = result ? result.started : undefined;
    bar.classList.toggle("ended-early", !complete);
    if (complete) bar.style.width = "100%";
    this.doneText = message || "program finished";
    $("prog-text").textContent = this.doneText;
  }
}
