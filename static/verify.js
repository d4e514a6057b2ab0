// "Check the twin": measured TCP positions (a CSV of joint angles and measured x, y, z, as the
// paper's Table 2, and rows typed here at the arm's pose or a taught position) against the
// model, drawn as the paper's Fig. 8 (error buckets per axis, the paper's shares beside), the
// deviation of every row, and a table of every row with its error (sortable, worst first).
// SVG drawn here: nothing from a CDN.

import { api } from "./api.js";

const NS = "http://www.w3.org/2000/svg";
const AXES = ["x", "y", "z"];
const COLOURS = { x: "#e4572e", y: "#29a36a", z: "#3a7bd5" };

/** CSV text -> [{joints: [5], measured: [3]}]. A header line and extra columns (such as the
 * model's own x, y, z in Table 2) are allowed; each row needs 5 angles then 3 coordinates. */
export function parseMeasurements(text) {
  const rows = [];
  text.split(/\r?\n/).forEach((line, i) => {
    const cells = line.split(/[,;\t]/).map((c) => c.trim());
    if (!line.trim() || line.trim().startsWith("#")) return;
    const nums = cells.map((c) => (c === "" ? NaN : Number(c)));
    if (rows.length === 0 && nums.every((v) => Number.isNaN(v))) return; // the header
    if (nums.length < 8 || nums.slice(0, 8).some((v) => !Number.isFinite(v))) {
      throw new Error(`line ${i + 1}: expected 5 joint angles (°) then the measured x, y, z ` +
        `(mm) as numbers, got "${line.slice(0, 60)}"`);
    }
    rows.push({ joints: nums.slice(0, 5), measured: nums.slice(5, 8), from: `line ${i + 1}` });
  });
  if (!rows.length) throw new Error("no measurement rows in the file");
  return rows;
}

function el(tag, attrs = {}, text) {
  const e = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

/** Fig. 8: for each axis, the share of rows in each error bucket; the paper's as outlines. */
export function drawBuckets(svg, report) {
  const W = 360, H = 200, left = 34, bottom = 40, top = 12;
  svg.replaceChildren();
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const n = report.measured.length;
  const labels = report.bucket_labels;
  const groupW = (W - left - 8) / labels.length;
  const barW = groupW / 4;
  const y = (pct) => H - bottom - (pct / 100) * (H - bottom - top);
  for (const pct of [0, 25, 50, 75, 100]) {
    svg.append(el("line", { x1: left, x2: W - 4, y1: y(pct), y2: y(pct), class: "grid" }));
    svg.append(el("text", { x: left - 4, y: y(pct) + 4, "text-anchor": "end" }, `${pct}%`));
  }
  labels.forEach((label, b) => {
    const gx = left + b * groupW;
    svg.append(el("text", { x: gx + groupW / 2, y: H - bottom + 16, "text-anchor": "middle" },
      label));
    AXES.forEach((axis, a) => {
      const count = report.buckets[a][b];
      const share = n ? (100 * count) / n : 0;
      const x = gx + barW * (a + 0.5);
      const bar = el("rect", {
        x, y: y(share), width: barW - 2, height: y(0) - y(share), fill: COLOURS[axis],
        class: "bucket", "data-axis": axis, "data-bucket": b, "data-count": count,
      });
      bar.append(el("title", {}, `${axis.toUpperCase()} ${label}: ${count} of ${n} rows`));
      svg.append(bar);
      const paper = report.paper_fig8[axis][b];
      svg.append(el("rect", {
        x, y: y(paper), width: barW - 2, height: y(0) - y(paper), class: "paper",
        "data-axis": axis, "data-bucket": b,
      }));
    });
  });
  AXES.forEach((axis, a) => {
    const lx = left + a * 70;
    svg.append(el("rect", { x: lx, y: H - 14, width: 10, height: 10, fill: COLOURS[axis] }));
    svg.append(el("text", { x: lx + 14, y: H - 5 }, axis.toUpperCase()));
  });
  svg.append(el("rect", { x: left + 210, y: H - 14, width: 10, height: 10, class: "paper" }));
  svg.append(el("text", { x: left + 224, y: H - 5 }, "paper"));
}

/** The measured-minus-model deviation of every row, per axis (mm), with a zero line. */
export function drawDeviations(svg, report) {
  const W = 360, H = 180, left = 34, bottom = 20, top = 10;
  svg.replaceChildren();
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const dev = report.deviation;
  const span = Math.max(1, ...dev.flat().map((v) => Math.abs(v)));
  const y = (v) => top + ((span - v) / (2 * span)) * (H - top - bottom);
  const x = (i) => left + ((i + 0.5) / dev.length) * (W - left - 6);
  for (const v of [-span, 0, span]) {
    svg.append(el("line", { x1: left, x2: W - 4, y1: y(v), y2: y(v),
      class: v === 0 ? "zero" : "grid" }));
    svg.append(el("text", { x: left - 4, y: y(v) + 4, "text-anchor": "end" }, v.toFixed(1)));
  }
  svg.append(el("text", { x: left, y: H - 4 }, `row 1 … ${dev.length}, mm`));
  dev.forEach((row, i) => AXES.forEach((axis, a) => {
    const dot = el("circle", { cx: x(i), cy: y(row[a]), r: 2.6, fill: COLOURS[axis],
      class: "dev", "data-axis": axis, "data-row": i + 1, "data-mm": row[a] });
    dot.append(el("title", {}, `row ${i + 1} ${axis.toUpperCase()}: ${row[a].toFixed(2)} mm`));
    svg.append(dot);
  }));
}

function summary(table, report) {
  table.replaceChildren();
  const head = table.insertRow();
  for (const h of ["", "mean |Δ|", "RMS", "max |Δ|"]) {
    const th = document.createElement("th");
    th.textContent = h;
    head.append(th);
  }
  const rows = AXES.map((a, i) => [a.toUpperCase(), report.axis_stats[i]]);
  rows.push(["3-D", report.distance_stats]);
  for (const [name, s] of rows) {
    const r = table.insertRow();
    r.dataset.axis = name;
    for (const v of [name, s.mean_abs, s.rms, s.max_abs]) {
      r.insertCell().textContent = typeof v === "number" ? `${v.toFixed(2)} mm` : v;
    }
  }
}

// ---- rows typed at the arm ------------------------------------------------------------------
const TYPED_KEY = "armpendant.measurements";
const $ = (id) => document.getElementById(id);
let typed = [];
try { typed = JSON.parse(localStorage.getItem(TYPED_KEY) || "[]") || []; } catch { typed = []; }
let positions = [];

function saveTyped() {
  localStorage.setItem(TYPED_KEY, JSON.stringify(typed));
  $("meas-count").textContent = typed.length
    ? `${typed.length} typed row${typed.length > 1 ? "s" : ""}` : "no typed rows";
}

/** The poses one can measure at: the arm's pose now, then every taught position. */
async function fillPoses() {
  try { positions = (await api("GET", "/positions")) || []; } catch { positions = []; }
  if (!Array.isArray(positions)) positions = positions.positions || [];
  const sel = $("meas-pose");
  const keep = sel.value;
  const opt = (value, text) => Object.assign(document.createElement("option"), { value, textContent: text });
  sel.replaceChildren(opt("now", "where the arm is now"),
    ...positions.map((p) => opt(String(p.id), `position "${p.name}"`)));
  if ([...sel.options].some((o) => o.value === keep)) sel.value = keep;
}

function addTyped() {
  const msg = $("verify-msg");
  const xyz = ["meas-x", "meas-y", "meas-z"].map((id) => $(id).value.trim());
  const nums = xyz.map((v) => Number(v.replace(",", ".")));
  if (xyz.some((v) => v === "") || nums.some((v) => !Number.isFinite(v))) {
    msg.textContent = "Type the measured x, y and z in mm (numbers), then Add row.";
    return;
  }
  let joints, from;
  const pick = $("meas-pose").value;
  if (pick === "now") {
    const s = window.__pendant && window.__pendant.state;
    if (!s || !Array.isArray(s.joints)) { msg.textContent = "No live pose from the arm yet."; return; }
    joints = s.joints.slice(0, 5);
    from = "typed at the arm's pose";
  } else {
    const p = positions.find((x) => String(x.id) === pick);
    if (!p) { msg.textContent = "That position is gone: pick another."; return; }
    joints = p.joints.slice(0, 5);
    from = `typed at "${p.name}"`;
  }
  typed.push({ joints, measured: nums, from });
  saveTyped();
  for (const id of ["meas-x", "meas-y", "meas-z"]) $(id).value = "";
  msg.textContent = `Row added (${from}). Tap Check to compare it with the model.`;
}

/** A CSV to fill in: one row per taught position (its joints), the measured x, y, z blank. */
function template() {
  const lines = ["# Measured TCP positions: fill x, y, z (mm, base frame) for each pose, then",
    "# choose this file in the Check tab. Add rows for other poses (5 joint angles first).",
    "j1,j2,j3,j4,j5,x,y,z"];
  for (const p of positions) lines.push(`${p.joints.slice(0, 5).join(",")},,,`);
  if (!positions.length) lines.push("0,0,0,0,0,,,");
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([lines.join("\n") + "\n"], { type: "text/csv" }));
  a.download = "armpendant-measurements.csv";
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

// ---- every row with its error, sortable -----------------------------------------------------
const COLUMNS = [
  ["#", (r) => r.n], ["from", (r) => r.from],
  ["x meas.", (r) => r.measured[0]], ["y meas.", (r) => r.measured[1]],
  ["z meas.", (r) => r.measured[2]],
  ["x model", (r) => r.model[0]], ["y model", (r) => r.model[1]], ["z model", (r) => r.model[2]],
  ["Δx", (r) => r.dev[0]], ["Δy", (r) => r.dev[1]], ["Δz", (r) => r.dev[2]],
  ["|Δ| mm", (r) => r.dist],
];
let table = { rows: [], col: COLUMNS.length - 1, desc: true }; // worst first

export function rowsOf(rows, report) {
  return rows.map((r, i) => ({
    n: i + 1, from: r.from || "", measured: r.measured, model: report.model[i],
    dev: report.deviation[i], dist: report.distance[i],
  }));
}

function drawRows() {
  const t = $("verify-rows");
  t.replaceChildren();
  const head = t.createTHead().insertRow();
  COLUMNS.forEach(([name], c) => {
    const th = document.createElement("th");
    th.textContent = name;
    th.scope = "col";
    th.tabIndex = 0;
    if (c === table.col) th.setAttribute("aria-sort", table.desc ? "descending" : "ascending");
    const sort = () => {
      table = { ...table, desc: c === table.col ? !table.desc : c >= 8, col: c }; // errors: worst first
      drawRows();
    };
    th.addEventListener("click", sort);
    th.addEventListener("keydown", (e) => { if (e.key === "Enter") sort(); });
    head.append(th);
  });
  const key = COLUMNS[table.col][1];
  const abs = table.col >= 8 && table.col <= 10; // a deviation sorts by its size
  const val = (r) => { const v = key(r); return abs && typeof v === "number" ? Math.abs(v) : v; };
  const sorted = [...table.rows].sort((a, b) => {
    const x = val(a), y = val(b);
    const c = typeof x === "number" ? x - y : String(x).localeCompare(String(y));
    return table.desc ? -c : c;
  });
  const body = t.createTBody();
  for (const r of sorted) {
    const tr = body.insertRow();
    tr.dataset.row = String(r.n);
    for (const [, get] of COLUMNS) {
      const v = get(r);
      tr.insertCell().textContent = typeof v === "number" && get !== COLUMNS[0][1] ? v.toFixed(1) : String(v);
    }
  }
}

function init() {
  const file = document.getElementById("verify-file");
  const run = document.getElementById("btn-verify");
  const msg = document.getElementById("verify-msg");
  const out = document.getElementById("verify-out");
  if (!file || !run) return;
  run.addEventListener("click", async () => {
    msg.textContent = "";
    out.hidden = true;
    const f = file.files && file.files[0];
    if (!f && !typed.length) {
      msg.textContent = "Choose a CSV file of measurements, or type one below, first.";
      return;
    }
    let rows = [];
    if (f) {
      try {
        rows = parseMeasurements(await f.text());
      } catch (e) {
        msg.textContent = `${f.name}: ${e.message}`;
        return;
      }
    }
    rows = [...rows, ...typed];
    const convention = document.getElementById("verify-paper").checked ? "paper" : "exact";
    run.disabled = true;
    try {
      const report = await api("POST", "/verify",
        { rows: rows.map((r) => ({ joints: r.joints, measured: r.measured })), convention });
      table = { rows: rowsOf(rows, report), col: COLUMNS.length - 1, desc: true };
      drawRows();
      drawBuckets(document.getElementById("verify-buckets"), report);
      drawDeviations(document.getElementById("verify-devs"), report);
      summary(document.getElementById("verify-table"), report);
      const what = [f ? `${rows.length - typed.length} from ${f.name}` : "",
        typed.length ? `${typed.length} typed` : ""].filter(Boolean).join(" and ");
      msg.textContent = `${rows.length} rows (${what}) checked against the model.`;
      out.hidden = false;
    } catch (e) {
      msg.textContent = `The server could not check them: ${e.message}`;
    } finally {
      run.disabled = false;
    }
  });
}

init();
if ($("meas-pose")) {
  saveTyped();
  fillPoses();
  document.querySelector("[data-tab=verify]").addEventListener("click", fillPoses);
  $("btn-meas-add").addEventListener("click", addTyped);
  $("btn-meas-clear").addEventListener("click", () => {
    typed = [];
    saveTyped();
    $("verify-msg").textContent = "Typed rows cleared.";
  });
  $("btn-verify-template").addEventListener("click", template);
}
