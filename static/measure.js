// "Measure the twin" (docs/camera.md): calibrate the camera, photograph the arm at the poses
// the server plans (it moves the arm through its safety core), fit, apply the trims.
import { api, identity, token, Refusal } from "./api.js";

const $ = (id) => document.getElementById(id);
let session = null;
let current = 0;

async function upload(path, form) {
  const headers = { "X-Client-Id": identity.id, "X-Client-Name": identity.name };
  if (token) headers.Authorization = `Bearer ${token}`;
  let resp;
  try {
    resp = await fetch(`api/v1${path}`, { method: "POST", headers, body: form });
  } catch (err) {
    throw new Refusal("network", `cannot reach the pendant server (${err.message})`, 0);
  }
  const data = await resp.json().catch(() => null);
  if (!resp.ok) {
    const e = (data && data.error) || {};
    throw new Refusal(e.code || `http_${resp.status}`, e.message || `HTTP ${resp.status}`,
      resp.status);
  }
  return data;
}

function say(id, text, bad = false) {
  const el = $(id);
  el.textContent = text;
  el.classList.toggle("err", bad);
}

const fmt = (v) => v.map((x) => x.toFixed(1)).join(" ");

function showTable(table) {
  $("table-out").hidden = !table;
  if (!table) return;
  $("table-summary").textContent =
    `${table.rows.length} poses measured: RMS ${table.rms_mm.toFixed(2)} mm, max ` +
    `${table.max_mm.toFixed(2)} mm (model vs measured)`;
  const body = $("table-rows");
  body.replaceChildren(...table.rows.map((r) => {
    const tr = document.createElement("tr");
    for (const text of [r.pose, fmt(r.model), fmt(r.measured), r.error_mm.toFixed(2)]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    return tr;
  }));
  const h = table.histogram;
  const top = Math.max(1, ...h.x, ...h.y, ...h.z);
  $("histogram").replaceChildren(...h.labels.flatMap((label, i) => ["x", "y", "z"].map((a) => {
    const d = document.createElement("div");
    d.style.height = `${(70 * h[a][i]) / top}px`;
    d.title = `${a} ${label}: ${h[a][i]} rows`;
    return d;
  })));
}

function showSession(state) {
  session = state.session;
  if (state.camera) {
    say("camera-msg", `camera calibrated: ${state.camera.image_size.join("x")}, focal ` +
      `${state.camera.focal_px} px, reprojection ${state.camera.reprojection_px} px`);
  }
  if (!session) return;
  const n = session.poses.length;
  const done = new Set(session.done);
  while (current < n && done.has(current)) current += 1;
  $("btn-go").disabled = current >= n;
  $("btn-go").textContent = current < n ? `Go to pose ${current + 1} of ${n}` : "All poses done";
  $("btn-fit").disabled = done.size < 8;
  showTable(session.table);
}

async function refresh() {
  showSession(await api("GET", "/camera"));
}

function guard(id, fn) {
  return async () => {
    try {
      await fn();
    } catch (err) {
      say(id, err.message, true);
    }
  };
}

$("btn-calibrate").addEventListener("click", guard("camera-msg", async () => {
  const files = $("board-photos").files;
  if (!files.length) throw new Error("choose the photos of the board first");
  const form = new FormData();
  for (const f of files) form.append("photos", f);
  say("camera-msg", `calibrating from ${files.length} photos...`);
  const r = await upload("/camera/calibrate", form);
  say("camera-msg", `camera calibrated from ${r.used} photos: reprojection ` +
    `${r.camera.reprojection_px} px, focal ${r.camera.focal_px} px`);
}));

$("btn-control").addEventListener("click", guard("pose-msg", async () => {
  await api("POST", "/control", { action: "takeover" });
  const st = await api("GET", "/state");
  if (st.estop) await api("POST", "/reset", {});
  if (!st.confirmed) await api("POST", "/confirm", {});
  say("pose-msg", "you have control");
}));

$("btn-start").addEventListener("click", guard("pose-msg", async () => {
  current = 0;
  const n = Number($("pose-count").value);
  showSession(await api("POST", "/camera/measure/start", { n }));
  say("pose-msg", `${n} poses planned: tap Go, wait for the arm to stop, take the photo`);
}));

$("btn-go").addEventListener("click", guard("pose-msg", async () => {
  const r = await api("POST", "/camera/measure/go", { index: current });
  $("pose-photo").disabled = false;
  $("pose-photo").dataset.index = String(current);
  say("pose-msg", `moving to pose ${current + 1} (${r.move.duration.toFixed(1)} s): take ` +
    "the photo when the arm has stopped");
}));

async function sendPhoto(blob, name) {
  const input = $("pose-photo");
  const form = new FormData();
  form.append("index", input.dataset.index);
  form.append("photo", blob, name);
  say("pose-msg", "locating the markers...");
  const r = await upload("/camera/measure/photo", form);
  input.value = "";
  input.disabled = true;
  showSession(r);
  const q = r.quality;
  say("pose-msg", `pose ${r.row + 1} measured (${q.sheet_markers}/${q.sheet_markers_of} ` +
    `sheet markers, ${q.cube_faces} cube faces, ${q.distance_m} m)`);
}

$("pose-photo").addEventListener("change", guard("pose-msg", async () => {
  const file = $("pose-photo").files[0];
  if (file) await sendPhoto(file, file.name);
}));

// The live camera needs a secure context (https, or this machine itself): over plain http
// on a LAN the file input above still opens the phone's camera.
if (window.isSecureContext && navigator.mediaDevices && navigator.mediaDevices.getUserMedia) {
  $("btn-live").hidden = false;
}

$("btn-live").addEventListener("click", guard("pose-msg", async () => {
  const stream = await navigator.mediaDevices.getUserMedia({
    video: { facingMode: "environment", width: { ideal: 1280 }, height: { ideal: 720 } },
  });
  $("live-video").srcObject = stream;
  $("live").hidden = false;
}));

$("btn-capture").addEventListener("click", guard("pose-msg", async () => {
  const video = $("live-video");
  if (!video.videoWidth) throw new Error("the camera has not started yet: wait a moment");
  if ($("pose-photo").disabled) throw new Error("tap Go first: the arm moves to the pose");
  const canvas = document.createElement("canvas");
  canvas.width = video.videoWidth;
  canvas.height = video.videoHeight;
  canvas.getContext("2d").drawImage(video, 0, 0);
  const blob = await new Promise((ok) => canvas.toBlob(ok, "image/jpeg", 0.92));
  await sendPhoto(blob, "live.jpg");
}));

$("btn-fit").addEventListener("click", guard("fit-msg", async () => {
  say("fit-msg", "fitting...");
  const f = await api("POST", "/camera/measure/fit");
  $("fit-out").hidden = false;
  $("fit-summary").textContent =
    `${f.poses} poses: RMS ${f.rms_before_mm} mm before, ${f.rms_fit_mm} mm fitted, ` +
    `${f.rms_leave_one_out_mm} mm leave-one-out` +
    (f.retake.length ? `; far off the fit, retake: poses ${f.retake.join(", ")}` : "");
  $("fit-rows").replaceChildren(...f.offsets_deg.map((dq, i) => {
    const tr = document.createElement("tr");
    for (const text of [i + 1, dq.toFixed(2), f.offsets_std_deg[i].toFixed(2),
      f.trims_now_us[i], f.trims_new_us[i]]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    return tr;
  }));
  say("fit-msg", "check the corrections, then apply them");
}));

$("btn-apply").addEventListener("click", () => {
  $("btn-apply-confirm").hidden = false;
});

$("btn-apply-confirm").addEventListener("click", guard("fit-msg", async () => {
  const r = await api("POST", "/camera/measure/apply", { confirm: true });
  $("btn-apply-confirm").hidden = true;
  say("fit-msg", `trims written: ${r.applied.trims_us.join(", ")} µs. Measure again to verify.`);
}));

$("btn-estop").addEventListener("click", () => {
  api("POST", "/estop", {}).catch((err) => say("pose-msg", err.message, true));
});

refresh().catch((err) => say("camera-msg", err.message, true));
