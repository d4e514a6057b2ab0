// REST client for /api/v1 (docs/api.md): identity headers, token, uniform refusals.

const BASE = "api/v1";

function randomId() {
  const a = new Uint8Array(16); // 128 bits: the id is a secret
  crypto.getRandomValues(a);
  return Array.from(a, (b) => b.toString(16).padStart(2, "0")).join("");
}

/** One client id per tab (sessionStorage survives reloads, not new tabs). The id is this
 * tab's secret (whoever sends it acts as this tab); `tag`, the non-secret name the state
 * shows for it, comes in the WebSocket hello reply. */
export const identity = (() => {
  let id = sessionStorage.getItem("armpendant.client_id");
  if (!id) {
    id = "web-" + randomId();
    sessionStorage.setItem("armpendant.client_id", id);
  }
  const coarse = window.matchMedia("(pointer: coarse)").matches;
  const name = localStorage.getItem("armpendant.name") || (coarse ? "phone" : "laptop");
  return { id, name, tag: null };
})();

/** The token comes once in the URL (?token=...) and is kept for this origin. */
export const token = (() => {
  const url = new URL(window.location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    localStorage.setItem("armpendant.token", fromUrl);
    url.searchParams.delete("token");
    history.replaceState(null, "", url.toString());
  }
  const t = fromUrl || localStorage.getItem("armpendant.token") || "";
  // The 3D view's relay (same origin) reads the token from this cookie.
  if (t) document.cookie = `armpendant_token=${encodeURIComponent(t)}; path=/; SameSite=Strict`;
  return t;
})();

let asked = false;
/** The server wants a token this page does not have: ask once, keep it, reload. */
function askForToken() {
  if (asked) return;
  asked = true;
  const t = prompt("This pendant needs its token (printed by 'armpendant serve'):");
  if (t && t.trim()) {
    localStorage.setItem("armpendant.token", t.trim());
    window.location.reload();
  }
}

/** A refused request: `code` is the API's stable word, `message` the human text. */
export class Refusal extends Error {
  constructor(code, message, status) {
    super(message);
    this.code = code;
    this.status = status;
  }
}

export async function api(method, path, body) {
  const headers = { "X-Client-Id": identity.id, "X-Client-Name": identity.name };
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  let resp;
  try {
    resp = await fetch(`${BASE}${path}`, {
      method, headers, body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (err) {
    throw new Refusal("network", `cannot reach the pendant server (${err.message})`, 0);
  }
  const text = await resp.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = null; }
  if (resp.status === 401) askForToken();
  if (!resp.ok) {
    const e = (data && data.error) || {};
    let msg = e.message;
    if (!msg && data && Array.isArray(data.detail)) {
      msg = data.detail.map((d) => d.msg).join("; ");
    }
    throw new Refusal(e.code || `http_${resp.status}`, msg || `HTTP ${resp.status}`, resp.status);
  }
  return data;
}

export function wsUrl() {
  const u = new URL(`${BASE}/ws`, window.location.href);
  u.protocol = u.protocol === "https:" ? "wss:" : "ws:";
  return u.toString();
}
