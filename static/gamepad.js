// Gamepad jogging (issue 15 item 1) through the browser's Gamepad API. Hold the enabling
// trigger and push a stick: the stick's axis jogs its mapped joint (Joints) or TCP axis (TCP),
// at a speed that follows how far it is pushed (beyond the deadzone). One stick axis at a time:
// the one pushed furthest. A button is the E-stop. Letting go of the trigger or the stick, the
// gamepad disconnecting or the tab hiding stops the jog at once; the server's deadman stops it
// too if this page goes silent. The mapping, deadzone and buttons are the user's (saved here).

const STICKS = ["Left stick X", "Left stick Y", "Right stick X", "Right stick Y"];
const BUTTONS = ["A", "B", "X", "Y", "LB", "RB", "LT", "RT", "Back", "Start"];
const JOINT_TARGETS = ["none", "1", "2", "3", "4", "5"];
const TCP_TARGETS = ["none", "x", "y", "z", "pitch"];
const POLL_MS = 50;
const KEY = "armpendant.gamepad";
export const DEFAULTS = {
  deadzone: 0.15,
  enable: 7, // RT: the enabling switch
  estop: 1, // B
  joint: ["1", "2", "5", "3"], // LX -> J1 base, LY -> J2 shoulder, RX -> J5, RY -> J3 elbow
  cartesian: ["y", "x", "pitch", "z"],
  invert: [false, true, false, true], // the standard mapping's "up" is negative
};

const $ = (id) => document.getElementById(id);

function load() {
  try {
    const saved = JSON.parse(localStorage.getItem(KEY) || "null");
    if (saved && typeof saved === "object") return { ...DEFAULTS, ...saved };
  } catch { /* a broken setting: the defaults */ }
  return { ...DEFAULTS };
}

/** The stick axis pushed furthest past the deadzone: {index, value, share 0..1} or null. */
export function dominantAxis(axes, deadzone) {
  let best = null;
  axes.slice(0, STICKS.length).forEach((v, index) => {
    const a = Math.abs(v);
    if (a > deadzone && (!best || a > Math.abs(best.value))) best = { index, value: v };
  });
  if (!best) return null;
  const share = (Math.abs(best.value) - deadzone) / (1 - deadzone);
  return { ...best, share: Math.max(0.05, Math.min(1, share)) };
}

export class GamepadJog {
  constructor({ link, jogger, estop }) {
    this.link = link;
    this.jogger = jogger;
    this.estop = estop;
    this.cfg = load();
    this.active = null; // {key, scale} of the jog this gamepad runs
    this.estopWas = false;
    this._settings();
    window.addEventListener("gamepadconnected", () => this.poll());
    window.addEventListener("gamepaddisconnected", () => this.end("gamepad disconnected"));
    document.addEventListener("visibilitychange", () => {
      if (document.hidden) this.end("tab hidden");
    });
    setInterval(() => this.poll(), POLL_MS);
  }

  pad() {
    const pads = navigator.getGamepads ? [...navigator.getGamepads()] : [];
    return pads.find((p) => p && p.connected) || null;
  }

  poll() {
    const p = this.pad();
    if (!p) {
      this.end("gamepad disconnected");
      this._status("none connected");
      return;
    }
    const pressed = (i) => !!p.buttons[i] && (p.buttons[i].pressed || p.buttons[i].value > 0.5);
    const stopNow = pressed(this.cfg.estop);
    if (stopNow && !this.estopWas) {
      this.end("E-stop");
      this.estop();
    }
    this.estopWas = stopNow;
    const enabled = pressed(this.cfg.enable) && !document.hidden;
    const axis = dominantAxis([...p.axes], this.cfg.deadzone);
    const space = this.jogger.space === "cartesian" ? "cartesian" : "joint";
    const target = axis && this.cfg[space][axis.index];
    if (!enabled || !axis || !target || target === "none") {
      this.end(enabled ? "stick released" : "enabling trigger released");
      this._status(`${p.id.slice(0, 40)}: ${enabled ? "push a stick" :
        `hold ${BUTTONS[this.cfg.enable]} to jog`}`);
      return;
    }
    const direction = (axis.value > 0 ? 1 : -1) * (this.cfg.invert[axis.index] ? -1 : 1);
    const scale = Math.round(axis.share * 100) / 100;
    const spec = space === "joint"
      ? { mode: "joint", axis: Number(target), direction, step: null, scale }
      : { mode: "cartesian", frame: this.jogger.frame, axis: target, direction, step: null, scale };
    const key = `${spec.mode}:${spec.axis}:${direction}:${spec.frame || ""}`;
    if (!this.active || this.active.key !== key) {
      this.active = { key, scale };
      this.link.jogStart(spec);
    } else if (Math.abs(scale - this.active.scale) >= 0.02) {
      this.active.scale = scale;
      this.link.jogScale(scale);
    }
    const name = space === "joint" ? `J${target}` : target;
    this._status(`jogging ${name} ${direction > 0 ? "+" : "−"} at ${Math.round(scale * 100)} %`);
  }

  end(reason) {
    if (!this.active) return;
    this.active = null;
    this.link.jogStop(reason);
  }

  _status(text) {
    const el = $("gamepad-status");
    if (el && el.textContent !== text) el.textContent = text;
  }

  _save() { localStorage.setItem(KEY, JSON.stringify(this.cfg)); }

  _select(label, options, value, onChange, names = options) {
    const sel = document.createElement("select");
    sel.setAttribute("aria-label", label);
    options.forEach((o, i) => {
      const opt = document.createElement("option");
      opt.value = String(o);
      opt.textContent = names[i];
      sel.append(opt);
    });
    sel.value = String(value);
    sel.addEventListener("change", () => { onChange(sel.value); this._save(); });
    return sel;
  }

  _settings() {
    const box = $("gamepad-map");
    if (!box) return;
    const rows = STICKS.map((stick, i) => {
      const row = document.createElement("div");
      row.className = "row wrap gamepad-row";
      const name = document.createElement("span");
      name.className = "grow";
      name.textContent = stick;
      const inv = document.createElement("input");
      inv.type = "checkbox";
      inv.checked = !!this.cfg.invert[i];
      inv.setAttribute("aria-label", `${stick}: invert`);
      inv.addEventListener("change", () => { this.cfg.invert[i] = inv.checked; this._save(); });
      const invLabel = document.createElement("label");
      invLabel.className = "check";
      invLabel.append(inv, " invert");
      row.append(name,
        this._select(`${stick} in Joints`, JOINT_TARGETS, this.cfg.joint[i],
          (v) => { this.cfg.joint[i] = v; }, JOINT_TARGETS.map((t) => (t === "none" ? "—" : `J${t}`))),
        this._select(`${stick} in TCP`, TCP_TARGETS, this.cfg.cartesian[i],
          (v) => { this.cfg.cartesian[i] = v; }, TCP_TARGETS.map((t) => (t === "none" ? "—" : t))),
        invLabel);
      return row;
    });
    const buttons = document.createElement("div");
    buttons.className = "row wrap";
    const idx = BUTTONS.map((_, i) => i);
    buttons.append(
      "Enable (hold) ", this._select("Enabling button", idx, this.cfg.enable,
        (v) => { this.cfg.enable = Number(v); }, BUTTONS),
      " E-stop ", this._select("E-stop button", idx, this.cfg.estop,
        (v) => { this.cfg.estop = Number(v); }, BUTTONS));
    const dz = document.createElement("input");
    Object.assign(dz, { type: "number", min: 0.05, max: 0.5, step: 0.05, value: this.cfg.deadzone });
    dz.setAttribute("aria-label", "Stick deadzone");
    dz.addEventListener("change", () => {
      const v = Number(dz.value);
      if (Number.isFinite(v) && v >= 0.05 && v <= 0.5) { this.cfg.deadzone = v; this._save(); }
      else dz.value = this.cfg.deadzone;
    });
    const dzLabel = document.createElement("label");
    dzLabel.append(" Deadzone ", dz);
    buttons.append(dzLabel);
    box.replaceChildren(...rows, buttons);
  }
}
