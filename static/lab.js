// The lab page: one card per arm from the lab server's WebSocket (which subscribes to the
// broker for us); Stop E-stops one arm at once, Stop all asks first (docs/lab.md).

const STALE_MS = 1500; // no state for this long: the card says so
const CONFIRM_DELAY_MS = 700; // the confirm button wakes up only after this: no double tap
const RENDER_MS = 100;

const arms = new Map(); // name -> {state, online, reply, seen, el, dirty}
let socket = null;
let link = null;
let backoff = 250;
const token = new URLSearchParams(location.search).get("token");

const $ = (id) => document.getElementById(id);

function wsUrl() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const query = token ? `?token=${encodeURIComponent(token)}` : "";
  return `${scheme}://${location.host}/api/lab/ws${query}`;
}

function arm(name) {
  let a = arms.get(name);
  if (!a) {
    a = { name, state: null, online: null, reply: null, seen: 0, el: null, dirty: true };
    arms.set(name, a);
  }
  return a;
}

function makeCard(a) {
  const el = $("card").content.firstElementChild.cloneNode(true);
  el.dataset.arm = a.name;
  el.querySelector(".name").textContent = a.name;
  el.querySelector(".stop-one").addEventListener("click", () => send({ type: "estop", arm: a.name, ref: `one-${a.name}-${Date.now()}` }));
  const names = [...arms.keys()].sort();
  const after = names.indexOf(a.name) + 1;
  const next = after < names.length ? arms.get(names[after]).el : null;
  $("arms").insertBefore(el, next && next.isConnected ? next : null);
  $("no-arms").hidden = true;
  return el;
}

const fmt = (v, d = 1) => (typeof v === "number" ? v.toFixed(d) : "–");

function render(a, now) {
  if (!a.el) a.el = makeCard(a);
  const el = a.el;
  const s = a.state;
  const online = a.online ? a.online.online !== false : !!s;
  const stale = !s || now - a.seenState > STALE_MS;
  el.classList.toggle("latched", !!(s && s.estop));
  el.classList.toggle("offline", !online);
  el.classList.toggle("stale", online && stale);
  el.dataset.mode = s ? s.mode : "";
  el.dataset.latched = s && s.estop ? "1" : "0";
  el.querySelector(".mode").textContent = s ? (s.estop ? `${s.mode} · latched` : s.mode) : "no state";
  el.querySelector(".joints").textContent = s ? s.joints.map((v) => fmt(v)).join("  ") : "–";
  const p = s && s.tcp ? s.tcp.position : null;
  el.querySelector(".tcp").textContent = p ? `${fmt(p[0])}, ${fmt(p[1])}, ${fmt(p[2])} mm` : "–";
  const c = s ? s.control || {} : {};
  el.querySelector(".owner").textContent = c.owner ? c.owner_name || `client ${c.owner}` : "nobody";
  const parts = [online ? "online" : "offline"];
  if (online && stale && s) parts.push(`no state for ${((now - a.seenState) / 1000).toFixed(0)} s`);
  if (s && s.link) parts.push(`arm ${s.link.status}`);
  if (a.reply && a.reply.ok === false) parts.push(`refused: ${a.reply.error.code}`);
  el.querySelector(".health").textContent = parts.join(" · ");
  const open = el.querySelector(".open");
  const url = a.online && a.online.url;
  if (url && /^https?:\/\//.test(url)) open.href = url;
  else open.removeAttribute("href");
}

function renderAll() {
  const now = Date.now();
  let latched = 0;
  for (const a of arms.values()) {
    if (a.state && a.state.estop) latched += 1;
    render(a, now);
  }
  $("count").textContent = `${arms.size} arm${arms.size === 1 ? "" : "s"}`;
  $("latched-count").textContent = `${latched} latched`;
  $("stop-all").disabled = arms.size === 0;
}

function showLink(l) {
  link = l;
  const pill = $("lab-link");
  const up = socket && socket.readyState === WebSocket.OPEN;
  const status = !up ? "down" : l ? l.status : "connecting";
  pill.dataset.state = status;
  pill.textContent = !up ? "lab server: unreachable" : `broker: ${status}${l && l.error ? ` (${l.error})` : ""}`;
}

function onMessage(msg) {
  if (msg.type === "arms") {
    for (const [name, d] of Object.entries(msg.arms)) {
      const a = arm(name);
      a.state = d.state;
      a.online = d.online;
      a.reply = d.reply;
      a.seenState = d.state ? Date.now() : 0;
    }
    showLink(msg.link);
  } else if (msg.type === "link") {
    showLink(msg.link);
  } else if (msg.type === "state" || msg.type === "online" || msg.type === "reply") {
    const a = arm(msg.arm);
    a[msg.type] = msg.data;
    if (msg.type === "state") a.seenState = Date.now();
  } else if (msg.type === "sent") {
    $("lab-error").textContent = "";
  } else if (msg.error) {
    $("lab-error").textContent = msg.error.message;
  }
}

function send(obj) {
  if (socket && socket.readyState === WebSocket.OPEN) {
    socket.send(JSON.stringify(obj));
    return true;
  }
  $("lab-error").textContent = "not sent: the lab server is unreachable; use each arm's own E-stop";
  return false;
}

function connect() {
  socket = new WebSocket(wsUrl());
  socket.onopen = () => {
    backoff = 250;
    showLink(link);
  };
  socket.onmessage = (ev) => onMessage(JSON.parse(ev.data));
  socket.onclose = () => {
    showLink(null);
    setTimeout(connect, backoff);
    backoff = Math.min(backoff * 2, 5000);
  };
}

// --- stop all: a dialog whose confirm button is elsewhere and wakes up after a pause ----

let armTimer = null;
function openConfirm() {
  const n = arms.size;
  $("confirm-text").textContent = `E-stop all ${n} arm${n === 1 ? "" : "s"}?`;
  $("confirm-all").textContent = `E-stop all ${n}`;
  $("confirm-all").dataset.count = String(n);
  $("confirm-all").disabled = true;
  $("confirm").hidden = false;
  clearTimeout(armTimer);
  armTimer = setTimeout(() => {
    $("confirm-all").disabled = false;
  }, CONFIRM_DELAY_MS);
}

function closeConfirm() {
  clearTimeout(armTimer);
  $("confirm").hidden = true;
  $("confirm-all").disabled = true;
}

$("stop-all").addEventListener("click", openConfirm);
$("cancel-all").addEventListener("click", closeConfirm);
$("confirm-all").addEventListener("click", () => {
  const count = Number($("confirm-all").dataset.count);
  send({ type: "estop_all", count, ref: `all-${Date.now()}` });
  closeConfirm();
});
document.addEventListener("keydown", (ev) => {
  if (ev.key === "Escape") closeConfirm();
});

setInterval(renderAll, RENDER_MS);
connect();
