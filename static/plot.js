// The program plot (issue 15 item 4): one pass of the selected program, planned by the server
// from where the arm is now (GET /programs/{id}/timeline), drawn as SVG here, nothing from a
// CDN: each joint's angle against time between its range limits (dashed), and the TCP speed
// with the straight-line speed cap; the steps as vertical lines, numbered.

import { api } from "./api.js";

const NS = "http://www.w3.org/2000/svg";
const COLOURS = ["#e4572e", "#29a36a", "#3a7bd5", "#b05fc4", "#d4a017"];
const W = 560, LEFT = 78, RIGHT = 8;
const STRIP = 52, GAP = 20, TOP = 16;

function el(tag, attrs = {}, text) {
  const e = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

const fmt = (v, d = 1) => Number(v).toFixed(d).replace(/\.0+$/, "");

function xScale(duration) {
  const span = Math.max(duration, 1e-6);
  return (t) => LEFT + (t / span) * (W - LEFT - RIGHT);
}

function stepLines(svg, tl, x, top, bottom) {
  for (const s of tl.steps) {
    if (s.t1 - s.t0 <= 0 && s.n !== 1) continue; // a speed step takes no time
    svg.append(el("line", { x1: x(s.t0), x2: x(s.t0), y1: top, y2: bottom, class: "grid" }));
    svg.append(el("text", { x: x(s.t0) + 2, y: top - 4, class: "step-no" }, String(s.n)));
  }
}

function polyline(xs, ys, attrs) {
  const pts = xs.map((xv, i) => `${xv.toFixed(1)},${ys[i].toFixed(1)}`).join(" ");
  return el("polyline", { points: pts, fill: "none", "stroke-width": 1.6, ...attrs });
}

/** Joint angles against time, one strip per joint, its range as the strip's dashed edges. */
export function drawJoints(svg, tl) {
  const n = tl.joints.length;
  const H = TOP + n * (STRIP + GAP) + 18;
  svg.replaceChildren();
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  svg.dataset.duration = tl.duration;
  const x = xScale(tl.duration);
  const xs = tl.t.map(x);
  stepLines(svg, tl, x, TOP, TOP + n * (STRIP + GAP) - GAP);
  tl.joints.forEach((j, i) => {
    const y0 = TOP + i * (STRIP + GAP); // the max limit's line
    const y1 = y0 + STRIP; // the min limit's line
    const y = (v) => y1 - ((v - j.min) / (j.max - j.min || 1)) * (y1 - y0);
    for (const [v, yy] of [[j.max, y0], [j.min, y1]]) {
      svg.append(el("line", { x1: LEFT, x2: W - RIGHT, y1: yy, y2: yy, class: "limit" }));
      svg.append(el("text", { x: LEFT - 4, y: yy + 4, "text-anchor": "end" }, `${fmt(v)}°`));
    }
    svg.append(el("text", { x: 2, y: y0 + STRIP / 2 + 4, class: "strip-name" }, `J${j.joint} ${j.name}`));
    const line = polyline(xs, tl.joints_deg.map((row) => y(row[i])), {
      stroke: COLOURS[i % COLOURS.length],
      class: "joint-curve",
      "data-joint": j.joint,
      "data-min": j.min,
      "data-max": j.max,
      "data-y-min": y1,
      "data-y-max": y0,
    });
    svg.append(line);
    const peak = `peak ${fmt(j.peak_speed)} of ${fmt(j.max_speed)} °/s`;
    svg.append(el("text", { x: W - RIGHT, y: y0 + 10, "text-anchor": "end", class: "peak" }, peak));
  });
  const base = TOP + n * (STRIP + GAP) + 4;
  svg.append(el("text", { x: LEFT, y: base + 10 }, "0 s"));
  svg.append(el("text", { x: W - RIGHT, y: base + 10, "text-anchor": "end" },
    `${fmt(tl.duration, 2)} s`));
}

/** TCP speed against time with the straight-line speed cap (at 100 %) dashed. */
export function drawSpeed(svg, tl) {
  const H = 150, bottom = 22, top = TOP;
  svg.replaceChildren();
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const vmax = Math.max(tl.tcp_limit_mm_s, ...tl.tcp_speed_mm_s) * 1.05;
  const x = xScale(tl.duration);
  const y = (v) => H - bottom - (v / vmax) * (H - bottom - top);
  stepLines(svg, tl, x, top, H - bottom);
  for (const v of [0, tl.tcp_limit_mm_s]) {
    svg.append(el("line", { x1: LEFT, x2: W - RIGHT, y1: y(v), y2: y(v),
      class: v ? "limit" : "zero" }));
    svg.append(el("text", { x: LEFT - 4, y: y(v) + 4, "text-anchor": "end" }, `${fmt(v, 0)}`));
  }
  svg.append(el("text", { x: 2, y: top + 10, class: "strip-name" }, "TCP mm/s"));
  svg.append(el("text", { x: W - RIGHT, y: y(tl.tcp_limit_mm_s) - 4, "text-anchor": "end",
    class: "peak" }, "straight-line cap"));
  svg.append(polyline(tl.t.map(x), tl.tcp_speed_mm_s.map(y), {
    stroke: "currentColor", class: "speed-curve",
  }));
  svg.append(el("text", { x: LEFT, y: H - 6 }, "0 s"));
  svg.append(el("text", { x: W - RIGHT, y: H - 6, "text-anchor": "end" },
    `${fmt(tl.duration, 2)} s`));
}

function summary(tl) {
  const steps = tl.steps.length;
  const head = `One pass: ${Number(tl.duration).toFixed(1)} s, ${steps} step${steps === 1 ? "" : "s"}, ` +
    "planned from where the arm is now at the current speed.";
  return tl.complete ? head : `${head} Stops early: ${tl.problems.join("; ")}`;
}

function init() {
  const button = document.getElementById("btn-prog-plot");
  if (!button) return;
  const out = document.getElementById("prog-plot");
  const msg = document.getElementById("plot-msg");
  button.addEventListener("click", async () => {
    const id = document.getElementById("prog-select").value;
    if (!id) {
      out.hidden = true;
      msg.textContent = "Save the program first: the plot is of a saved program.";
      return;
    }
    msg.textContent = "planning…";
    try {
      const tl = await api("GET", `/programs/${id}/timeline`);
      drawJoints(document.getElementById("plot-joints"), tl);
      drawSpeed(document.getElementById("plot-speed"), tl);
      msg.textContent = summary(tl);
      msg.classList.toggle("bad", !tl.complete);
      out.hidden = false;
    } catch (e) {
      out.hidden = true;
      msg.textContent = `No plot: ${e.message || e}`;
    }
  });
  // a plot is of the program as saved: another program hides it
  document.getElementById("prog-select").addEventListener("change", () => {
    out.hidden = true;
    msg.textContent = "";
  });
}

init();
