// Backup and restore in the page (issue 12 item 10): download everything taught (GET /export)
// as a file; restore one with a preview of the names that already exist and a choice (replace
// them or keep the ones here); download a program as a stand-alone Python script. Nothing is
// deleted by a restore: it only adds, or replaces what the user chose to replace.

import { api, identity, token } from "./api.js";
import { plain } from "./messages.js";

const $ = (id) => document.getElementById(id);
let pending = null; // the parsed backup waiting for the user's choice

function save(blob, filename) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = filename;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
}

const say = (text) => { $("backup-msg").textContent = text; };

async function download() {
  try {
    const data = await api("GET", "/export");
    const day = new Date().toISOString().slice(0, 10);
    save(new Blob([JSON.stringify(data, null, 1)], { type: "application/json" }),
      `armpendant-backup-${day}.json`);
    say(`backup of ${data.positions.length} positions and ${data.programs.length} programs downloaded`);
  } catch (e) {
    say(`No backup: ${plain(e.message || String(e))}`);
  }
}

async function preview(file) {
  let data;
  try {
    data = JSON.parse(await file.text());
  } catch {
    say(`${file.name} is not a backup file (not JSON)`);
    return;
  }
  if (!data || !Array.isArray(data.positions) || !Array.isArray(data.programs)) {
    say(`${file.name} is not an armpendant backup (no positions and programs lists)`);
    return;
  }
  const [have, progs] = await Promise.all([api("GET", "/positions"), api("GET", "/programs")]);
  const names = new Set((Array.isArray(have) ? have : have.positions || []).map((p) => p.name));
  const pnames = new Set((Array.isArray(progs) ? progs : progs.programs || []).map((p) => p.name));
  const clashP = data.positions.filter((p) => names.has(p.name)).length;
  const clashG = data.programs.filter((p) => pnames.has(p.name)).length;
  pending = data;
  $("restore-preview").hidden = false;
  const what = `${file.name}: ${data.positions.length} positions, ${data.programs.length} programs`;
  if (!clashP && !clashG) {
    $("restore-text").textContent = `${what}; no name exists here yet.`;
    $("btn-restore-replace").hidden = true;
    $("btn-restore-skip").textContent = "Restore";
  } else {
    $("restore-text").textContent = `${what}; ${clashP} position and ${clashG} program names ` +
      "exist here already: replace those with the file's, or keep the ones here?";
    $("btn-restore-replace").hidden = false;
    $("btn-restore-skip").textContent = "Keep mine, add the rest";
  }
}

async function restore(onConflict) {
  if (!pending) return;
  const data = pending;
  pending = null;
  $("restore-preview").hidden = true;
  try {
    const r = await api("POST", "/import", { ...data, on_conflict: onConflict });
    const rep = r.imported || {};
    const n = (k, what) => (rep[k] && rep[k][what]) || 0;
    say(`restored: ${n("positions", "added")} positions and ${n("programs", "added")} programs ` +
      `added, ${n("positions", "replaced") + n("programs", "replaced")} replaced, ` +
      `${n("positions", "skipped") + n("programs", "skipped")} kept as they were`);
    window.dispatchEvent(new Event("armpendant:taught")); // the lists reload
  } catch (e) {
    say(`Not restored, nothing changed: ${plain(e.message || String(e))}`);
  }
}

/** The selected program as a Python script (standard library only) that replays it. */
async function script() {
  const id = $("prog-select").value;
  if (!id) { $("plot-msg").textContent = "Save the program first: the script is of a saved program."; return; }
  const headers = { "X-Client-Id": identity.id };
  if (token) headers.Authorization = `Bearer ${token}`;
  const r = await fetch(`api/v1/programs/${id}/script`, { headers });
  if (!r.ok) { $("plot-msg").textContent = `No script: HTTP ${r.status}`; return; }
  const name = /filename="([^"]+)"/.exec(r.headers.get("Content-Disposition") || "");
  save(await r.blob(), name ? name[1] : `program-${id}.py`);
}

function init() {
  if (!$("btn-backup")) return;
  $("btn-backup").addEventListener("click", download);
  $("restore-file").addEventListener("change", (e) => {
    const f = e.target.files[0];
    e.target.value = "";
    if (f) preview(f);
  });
  $("btn-restore-replace").addEventListener("click", () => restore("replace"));
  $("btn-restore-skip").addEventListener("click", () => restore("skip"));
  $("btn-restore-cancel").addEventListener("click", () => {
    pending = null;
    $("restore-preview").hidden = true;
    say("restore cancelled: nothing changed");
  });
  $("btn-prog-script").addEventListener("click", script);
}

init();
