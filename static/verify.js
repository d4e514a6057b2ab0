// "Check the twin": measured TCP positions (a CSV of joint angles and measured x, y, z, as the
// paper's Table 2) against the model, drawn as the paper's Fig. 8 (error buckets per axis, the
// paper's shares beside) and the deviation of every row. SVG drawn here: nothing from a CDN.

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
    rows.push({ joints: nums.slice(0, 5), measured: nums.slice(5, 8) });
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
    if (!f) {
      msg.textContent = "Choose a CSV file of measurements first.";
      return;
    }
    let rows;
    try {
      rows = parseMeasurements(await f.text());
    } catch (e) {
      msg.textContent = `${f.name}: ${e.message}`;
      return;
    }
    const convention = document.getElementById("verify-paper").checked ? "paper" : "exact";
    run.disabled = true;
    try {
      const report = await api("POST", "/verify", { rows, convention });
      drawBuckets(document.getElementById("verify-buckets"), report);
      drawDeviations(document.getElementById("verify-devs"), report);
      summary(document.getElementById("verify-table"), report);
      msg.textContent = `${rows.length} rows from ${f.name} checked against the model.`;
      out.hidden = false;
    } catch (e) {
      msg.textContent = `The server could not check them: ${e.message}`;
    } finally {
      run.disabled = false;
    }
  });
}

init();
