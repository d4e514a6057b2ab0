// Program step types in the page: how each is added (its form) and how it reads in the list.
// One entry per type, under the same `type` as its class in app/server/steps.py (the schema,
// checks, execution, script line and path preview live there). A new step type is an entry
// here and a class there.

import { askForm, choice, numberField } from "./dialog.js";

function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  Object.assign(e, props);
  e.append(...children);
  return e;
}

function addButton(id, text, onClick) {
  const b = el("button", { type: "button", id, textContent: text });
  b.addEventListener("click", onClick);
  return b;
}

function numberInput(id, label, { min, max, step, value }) {
  const input = el("input", { id, type: "number", min, max, step, value });
  input.setAttribute("aria-label", label);
  return input;
}

/** A visible caption for an input ("Speed % [50]"), the input inside it. */
function captioned(text, input) {
  return el("label", { className: "step-field" }, `${text} `, input);
}

/** The value of a number input if it is within its min..max, else an Error saying so. */
function inRange(input, what) {
  const v = Number(input.value);
  const min = Number(input.min);
  const max = Number(input.max);
  if (input.value === "" || !Number.isFinite(v) || v < min || v > max) {
    return new Error(`${what} must be ${min}..${max}`);
  }
  return v;
}

/** A number field's value if it is within min..max ("" allowed when `optional`: null), else
 * an Error saying the range. */
function readNumber(input, what, min, max, optional = false) {
  const t = String(input.value).trim();
  if (t === "" && optional) return null;
  const v = Number(t.replace(",", "."));
  if (t === "" || !Number.isFinite(v) || v < min || v > max) {
    return new Error(`${what} must be a number from ${min} to ${max}`);
  }
  return v;
}

/** The edit dialog of a step with one number. */
function oneNumber(title, label, value, min, max, apply) {
  const input = numberField(label, { min, max, value });
  return {
    title,
    fields: [{ label: `${label} (${min}..${max})`, control: input }],
    read: () => {
      const v = readNumber(input, label.toLowerCase(), min, max);
      return v instanceof Error ? v : apply(v);
    },
  };
}

// ctx: { positions() -> taught positions, add(step), notify(error) }
export const STEP_TYPES = {
  move: {
    form(ctx) {
      // (the position list fills #step-pos as positions change: teach.js)
      const pos = el("select", { id: "step-pos" });
      pos.setAttribute("aria-label", "Position for a move step");
      const kind = el("select", { id: "step-kind" },
        el("option", { value: "joint", textContent: "joint" }),
        el("option", { value: "linear", textContent: "linear" }));
      kind.setAttribute("aria-label", "Move kind");
      return [pos, kind, addButton("btn-add-move", "+ Move", () => {
        const pid = Number(pos.value);
        if (!pid) { ctx.notify(new Error("save a position first, then add it as a step")); return; }
        ctx.add({ type: "move", position_id: pid, kind: kind.value });
      })];
    },
    // another position, another kind (chosen from a list), another speed
    edit(s, positions) {
      const pos = choice("Position", positions.map((p) => [p.id, p.name]), s.position_id);
      if (!positions.some((p) => p.id === s.position_id)) {
        pos.prepend(el("option", { value: s.position_id, textContent: `#${s.position_id} (deleted)` }));
        pos.value = String(s.position_id);
      }
      const kind = choice("Move kind", [["joint", "joint (each joint at its speed)"],
        ["linear", "linear (a straight line)"]], s.kind || "joint");
      const speed = numberField("Speed %", { min: 1, max: 100, step: 1, value: s.speed_percent ?? "" });
      speed.placeholder = "the speed override";
      return {
        title: "Edit move step",
        fields: [{ label: "To position", control: pos }, { label: "Kind", control: kind },
          { label: "Speed % (1..100; empty: the speed override)", control: speed }],
        read: () => {
          const v = readNumber(speed, "the speed", 1, 100, true);
          if (v instanceof Error) return v;
          const step = { ...s, position_id: Number(pos.value), kind: kind.value };
          delete step.speed_percent;
          return v === null ? step : { ...step, speed_percent: v };
        },
      };
    },
    text(s, positions) {
      const p = positions.find((x) => x.id === s.position_id);
      const speed = s.speed_percent != null ? ` at ${s.speed_percent} %` : "";
      return `move ${s.kind || "joint"} → ${p ? p.name : `#${s.position_id}`}${speed}`;
    },
  },
  gripper: {
    form(ctx) {
      return [
        addButton("btn-add-open", "+ Open", () => ctx.add({ type: "gripper", action: "open" })),
        addButton("btn-add-close", "+ Close", () => ctx.add({ type: "gripper", action: "close" })),
      ];
    },
    edit(s) {
      const action = choice("Gripper", [["open", "open"], ["close", "close"],
        ["angle", "an angle"]], s.action || "angle");
      const angle = numberField("Angle (degrees)", { min: 0, max: 180, value: s.angle ?? "" });
      return {
        title: "Edit gripper step",
        fields: [{ label: "Gripper", control: action },
          { label: "Angle, degrees (for \"an angle\")", control: angle }],
        read: () => {
          if (action.value !== "angle") return { type: "gripper", action: action.value };
          const v = readNumber(angle, "the gripper angle", 0, 180);
          // the server checks the robot's own gripper range
          return v instanceof Error ? v : { type: "gripper", angle: v };
        },
      };
    },
    text: (s) => (s.action ? `gripper ${s.action}` : `gripper ${s.angle}°`),
  },
  wait: {
    form(ctx) {
      return [addButton("btn-add-wait", "+ Wait 0.5 s", () => ctx.add({ type: "wait", seconds: 0.5 }))];
    },
    edit: (s) => oneNumber("Edit wait step", "Wait, seconds", s.seconds, 0, 3600,
      (v) => ({ ...s, seconds: v })),
    text: (s) => `wait ${s.seconds} s`,
  },
  set_speed: {
    form(ctx) {
      const percent = numberInput("step-speed", "Speed override for the steps after it (%)",
        { min: 1, max: 100, step: 1, value: 50 });
      return [captioned("Speed %", percent), addButton("btn-add-speed", "+ Speed", () => {
        const v = inRange(percent, "the speed"); // as PUT /speed: 1..100 %
        if (v instanceof Error) { ctx.notify(v); return; }
        ctx.add({ type: "set_speed", percent: v });
      })];
    },
    edit: (s) => oneNumber("Edit speed step", "Speed override from here on, %", s.percent, 1,
      100, (v) => ({ ...s, percent: v })),
    text: (s) => `speed ${s.percent} % from here on`,
  },
  path: {
    // recorded in the Jog tab while jogging (static/recorder.js), added to the draft from there
    form() {
      return [el("span", { className: "hint step-field",
        textContent: "Paths: record one in the Jog tab while you jog." })];
    },
    edit: (s) => oneNumber("Edit path step", "Replay speed, % of the recorded speed",
      s.speed_percent ?? 100, 25, 200, (v) => ({ ...s, speed_percent: v })),
    text: (s) => {
      const secs = s.t[s.t.length - 1];
      return `path ${secs.toFixed(1)} s (${s.t.length} samples) at ${s.speed_percent ?? 100} %`;
    },
  },
};

/** Every type's form, in one row of controls. */
export function renderStepForms(container, ctx) {
  container.replaceChildren(...Object.values(STEP_TYPES).flatMap((t) => t.form(ctx)));
}

/** A step changed by the user in its type's own dialog: resolves to the new step, null
 * (cancelled) or an Error (the type cannot be edited). */
export async function editStep(step, positions) {
  const type = STEP_TYPES[step.type];
  if (!type || !type.edit) return new Error(`a ${step.type} step cannot be edited`);
  return askForm(type.edit(step, positions));
}

/** A step as the program's step list shows it. */
export function stepText(step, positions) {
  const type = STEP_TYPES[step.type];
  return type ? type.text(step, positions) : `${step.type} (unknown step type)`;
}
