// Choose the arm's port and baud from the page (issue 13 item 1): the ports this machine has
// (USB with their names, Bluetooth rfcomm, the simulated arm), connected at once without a
// server restart and remembered for the next start. A port that does not answer as the
// armpendant firmware is refused with the reason and what to do; the arm stays where it was.

import { api } from "./api.js";
import { plain } from "./messages.js";

const $ = (id) => document.getElementById(id);

function option(value, text) {
  const o = document.createElement("option");
  o.value = String(value);
  o.textContent = text;
  return o;
}

async function refresh() {
  let r;
  try { r = await api("GET", "/ports"); } catch { return; }
  // a list to pick from, and any port or pyserial URL may be typed
  $("link-ports").replaceChildren(...r.ports.map((p) => option(p.device,
    p.kind === "sim" ? "the simulated arm" : p.description || p.kind)));
  if (!$("link-port").value) $("link-port").value = r.current.port;
  $("link-baud").replaceChildren(...r.bauds.map((b) => option(b, `${b} baud`)));
  $("link-baud").value = String(r.current.baud);
}

function init() {
  if (!$("btn-link-connect")) return;
  refresh();
  $("link-port").addEventListener("focus", refresh);
  $("btn-link-disconnect").addEventListener("click", async () => {
    try {
      await api("POST", "/link/disconnect", {});
      $("link-msg").textContent = "the pendant let go of the arm's port (Connect to drive it again)";
    } catch (e) {
      $("link-msg").textContent = `Not disconnected: ${plain(e.message || String(e))}`;
    }
  });
  $("btn-link-connect").addEventListener("click", async () => {
    const port = $("link-port").value.trim();
    if (!port) { $("link-msg").textContent = "Type or pick the arm's port first."; return; }
    const baud = Number($("link-baud").value);
    $("link-msg").textContent = `connecting to ${port} at ${baud} baud…`;
    try {
      await api("POST", "/link", { port, baud });
      $("link-msg").textContent = `the arm is now on ${port} at ${baud} baud (kept for the next start)`;
    } catch (e) {
      $("link-msg").textContent = `Not switched: ${plain(e.message || String(e))}`;
    }
  });
}

init();
