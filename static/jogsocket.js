// Web Worker: owns the pendant WebSocket (its reads are not held up by the page's rendering).
// The jog heartbeat is the page's: the main thread ticks ("beat") every 100 ms while a finger
// holds a jog button, and each tick sends exactly one heartbeat, at once. The worker never
// beats on its own, so a hung or frozen page sends nothing and the server's deadman stops
// the arm within its deadman time of the page's last tick (docs/api.md, "Deadman").

let url = null;
let hello = null;
let sock = null;
let backoff = 500;
let jog = null; // {spec, scale}
let lastBeat = 0;
let maxGap = 0;
let beats = 0;
let gaps = []; // recent heartbeat intervals, ms (for the benchmark)
let nextId = 1;

function post(kind, extra) { self.postMessage({ kind, ...extra }); }

function send(msg) {
  if (sock && sock.readyState === WebSocket.OPEN) {
    sock.send(JSON.stringify(msg));
    return true;
  }
  return false;
}

function stopJog(reason, tellServer) {
  if (!jog) return;
  jog = null;
  if (tellServer) send({ type: "jog_stop", id: nextId++ });
  post("jog", { active: false, reason });
}

/** One heartbeat for one main-thread tick (never for a tick that did not come). */
function beat() {
  if (!jog) return;
  const now = performance.now();
  if (lastBeat) {
    maxGap = Math.max(maxGap, now - lastBeat);
    gaps.push(now - lastBeat);
    if (gaps.length > 2000) gaps.shift();
  }
  lastBeat = now;
  beats += 1;
  // a gamepad jog's speed follows the stick: the heartbeat carries its share (0..1)
  send(jog.scale !== undefined ? { type: "heartbeat", scale: jog.scale } : { type: "heartbeat" });
}

function startJog(spec, ref) {
  if (!send({ type: "jog_start", ...spec, id: ref })) {
    jog = null;
    post("jog", { active: false, reason: "not connected" });
    return;
  }
  lastBeat = 0;
  jog = { spec, scale: spec.scale };
  post("jog", { active: true });
}

function connect() {
  if (!url) return;
  post("socket", { state: "connecting" });
  const s = new WebSocket(url);
  sock = s;
  s.onopen = () => {
    backoff = 500;
    s.send(JSON.stringify(hello));
    post("socket", { state: "open" });
  };
  s.onmessage = (ev) => {
    let data;
    try { data = JSON.parse(ev.data); } catch { return; }
    post("msg", { data });
  };
  s.onclose = (ev) => {
    if (sock !== s) return;
    sock = null;
    stopJog("connection lost", false);
    post("socket", { state: "closed", code: ev.code, reason: ev.reason });
    setTimeout(connect, backoff);
    backoff = Math.min(backoff * 2, 5000);
  };
}

self.onmessage = (ev) => {
  const m = ev.data;
  switch (m.cmd) {
    case "open":
      url = m.url;
      hello = m.hello;
      connect();
      break;
    case "jog_start":
      startJog(m.spec, m.ref);
      break;
    case "jog_stop":
      if (jog) stopJog(m.reason || "released", true);
      else send({ type: "jog_stop", id: nextId++ });
      break;
    case "jog_scale":
      if (jog) jog.scale = m.scale;
      break;
    case "name":
      if (hello) hello = { ...hello, name: m.name };
      break;
    case "beat":
      beat();
      break;
    case "send":
      if (!send(m.msg)) post("unsent", { msg: m.msg });
      break;
    case "stats":
      post("stats", { maxGap, beats, gaps, jogging: !!jog });
      break;
    case "reset_stats":
      maxGap = 0;
      beats = 0;
      gaps = [];
      break;
  }
};
