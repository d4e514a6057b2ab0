// Program step types in the page: how each is added (its form) and how it reads in the list.
// One entry per type, under the same `type` as its class in app/server/steps.py (the schema,
// checks, execution, script line and path preview live there). A new step type is an entry
// here and a class there.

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

/** Ask for a number in min..max: the number, null (cancelled) or an Error saying the range. */
function askNumber(question, now, min, max) {
  const text = prompt(`${question} (${min}..${max})`, now === undefined ? "" : String(now));
  if (text === null) return null;
  const v = Number(text.trim());
  if (text.trim() === "" || !Number.isFinite(v) || v < min || v > max) {
    return new Error(`${question.toLowerCase()} must be a number from ${min} to ${max}`);
  }
  return v;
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
    edit(s) {
      const kind = prompt('Move kind: "joint" or "linear" (a straight line)', s.kind || "joint");
      if (kind === null) return null;
      if (!["joint", "linear"].includes(kind.trim())) {
        return new Error('the move kind must be "joint" or "linear"');
      }
      const text = prompt("Speed % for this move (1..100; empty: the speed override)",
        s.speed_percent ?? "");
      if (text === null) return null;
      const step = { ...s, kind: kind.trim() };
      delete step.speed_percent;
      if (text.trim() === "") return step;
      const v = Number(text);
      if (!Number.isFinite(v) || v < 1 || v > 100) return new Error("the speed must be 1..100 %");
      return { ...step, speed_percent: v };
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
      const text = prompt('Gripper: "open", "close" or an angle in degrees',
        s.action || String(s.angle));
      if (text === null) return null;
      const t = text.trim();
      if (t === "open" || t === "close") return { type: "gripper", action: t };
      const v = Number(t);
      if (t === "" || !Number.isFinite(v)) {
        return new Error('the gripper step takes "open", "close" or an angle in degrees');
      }
      return { type: "gripper", angle: v }; // the server checks the robot's gripper range
    },
    text: (s) => (s.action ? `gripper ${s.action}` : `gripper ${s.angle}°`),
  },
  wait: {
    form(ctx) {
      return [addButton("btn-add-wait", "+ Wait 0.5 s", () => ctx.add({ type: "wait", seconds: 0.5 }))];
    },
    edit(s) {
      const v = askNumber("Wait, in seconds", s.seconds, 0, 3600);
      return v === null || v instanceof Error ? v : { ...s, seconds: v };
    },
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
    edit(s) {
      const v = askNumber("Speed override from this step on, %", s.percent, 1, 100);
      return v === null || v instanceof Error ? v : { ...s, percent: v };
    },
    text: (s) => `speed ${s.percent} % from here on`,
  },
  path: {
    // recorded in the Jog tab while jogging (static/recorder.js), added to the draft from there
    form() {
      return [el("span", { className: "hint step-field",
        textContent: "Paths: record one in the Jog tab while you jog." })];
    },
    edit(s) {
      const v = askNumber("Replay speed, % of the recorded speed", s.speed_percent ?? 100, 25, 200);
      return v === null || v instanceof Error ? v : { ...s, speed_percent: v };
    },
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

/** A step changed by the user (its type's own questions): the new step, null or an Error. */
export function editStep(step) {
  const type = STEP_TYPES[step.type];
  return type && type.edit ? type.edit(step) : new Error(`a ${step.type} step cannot be edited`);
}

/** A step as the program's step list shows it. */
export function stepText(step, positions) {
  const type = STEP_TYPES[step.type];
  return type ? type.text(step, positions) : `${step.type} (unknown step type)`;
}
