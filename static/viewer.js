// The embedded 3D view: the page's own view (one client with the page) and its camera buttons.
//
// The page asks the server for a view key (POST viser/key with its client id) and loads the
// view from viser/k/KEY/: the server then knows that view is this page's, so its sliders act
// with the page's control (no "Take control" from yourself). The key is not the client id.
// After the server restarts the key is unknown; the page asks for a new one when its own
// socket is back.

import { identity, token } from "./api.js";

function headers() {
  const h = { "Content-Type": "application/json", "X-Client-Id": identity.id,
    "X-Client-Name": identity.name };
  if (token) h.Authorization = `Bearer ${token}`;
  return h;
}

export class EmbeddedView {
  /** `frame`: the iframe; `query`: the view's options (embed, fps, ...). */
  constructor(frame, query) {
    this.frame = frame;
    this.query = query;
    this.key = null;
  }

  async load() {
    let path = "viser/";
    try {
      const r = await fetch("viser/key", { method: "POST", headers: headers(), body: "{}" });
      if (r.ok) {
        const d = await r.json();
        this.key = d.key;
        path = d.path.replace(/^\//, "");
      }
    } catch { /* the view still shows, as the 3D view's own client */ }
    this.frame.src = `${path}?${this.query}`;
  }

  /** Frame the arm's reach from a named direction (default, front, side, top). */
  async show(view) {
    if (!this.key) return false;
    try {
      const r = await fetch("viser/camera", {
        method: "POST", headers: headers(), body: JSON.stringify({ key: this.key, view }),
      });
      if (r.status === 404) { await this.load(); return false; }
      return r.ok;
    } catch {
      return false;
    }
  }
}

/** The camera buttons over the view: "View" opens Reset / Front / Side / Top. */
export function wireViewButtons(view, toggle, menu) {
  const close = () => { menu.hidden = true; toggle.setAttribute("aria-expanded", "false"); };
  toggle.addEventListener("click", () => {
    const open = menu.hidden;
    menu.hidden = !open;
    toggle.setAttribute("aria-expanded", String(open));
  });
  menu.querySelectorAll("[data-view]").forEach((b) => {
    b.addEventListener("click", () => { view.show(b.dataset.view); close(); });
  });
  return close;
}

const HIDDEN_KEY = "armpendant.view3d";

/** Whether this device's person hid the 3D view (kept for the next visit). */
export function viewHidden() {
  return localStorage.getItem(HIDDEN_KEY) === "off";
}

/**
 * "Hide 3D" in the camera menu (`closeMenu`, from wireViewButtons, closes that menu) and
 * "Show 3D view" in its place: a hidden view is unloaded (the frame goes blank, so its drawing
 * and its socket stop) and the pane shrinks to one line; the choice is kept on this device. Drawing the view is what costs a phone its battery, and a
 * device without a GPU its speed.
 */
export function wireHideButtons(view, { pane, frame, off, offText, show, hide, closeMenu, buttons }) {
  const apply = (hidden) => {
    pane.classList.toggle("view-hidden", hidden);
    frame.hidden = hidden;
    off.hidden = !hidden;
    offText.textContent = "3D view hidden";
    show.hidden = !hidden;
    for (const b of buttons) b.hidden = hidden;
  };
  hide.addEventListener("click", () => {
    localStorage.setItem(HIDDEN_KEY, "off");
    closeMenu();
    frame.src = "about:blank";
    apply(true);
  });
  show.addEventListener("click", async () => {
    localStorage.removeItem(HIDDEN_KEY);
    apply(false);
    await view.load();
  });
  apply(viewHidden());
}
