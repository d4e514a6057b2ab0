// An in-page dialog (no native prompt(): it blocks the page, a jog heartbeat with it, and
// offers only free text). A form of labelled controls, OK and Cancel; OK checks the values
// and keeps the dialog open with the reason while they are not allowed.

function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  Object.assign(e, props);
  e.append(...children);
  return e;
}

/**
 * Show a dialog: `fields` are [{label, control}] (inputs, selects), `read()` turns them into
 * a value or an Error (shown in the dialog, which stays open). Resolves to the value, or null
 * when cancelled; `alt` ({text, value}) is a third button resolving to its value.
 */
export function askForm({ title, fields, read, ok = "OK", alt = null, text = null }) {
  return new Promise((resolve) => {
    const error = el("p", { className: "dialog-error", role: "alert" });
    error.hidden = true;
    const okBtn = el("button", { type: "submit", textContent: ok, className: "go" });
    const cancel = el("button", { type: "button", textContent: "Cancel" });
    const extra = alt ? [el("button", { type: "button", textContent: alt.text })] : [];
    // noValidate: the browser's own range check would block OK silently; read() says why
    const form = el("form", { method: "dialog", className: "dialog-form", noValidate: true },
      el("h3", { textContent: title }),
      ...(text ? [el("p", { textContent: text })] : []),
      ...fields.map((f) => el("label", { className: "dialog-field" },
        el("span", { textContent: f.label }), f.control)),
      error,
      el("div", { className: "row dialog-buttons" }, cancel, ...extra, okBtn));
    const dlg = el("dialog", { className: "page-dialog" }, form);
    dlg.setAttribute("aria-label", title);
    let done = false;
    const finish = (value) => {
      if (done) return;
      done = true;
      dlg.close();
      dlg.remove();
      resolve(value);
    };
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      const v = read();
      if (v instanceof Error) {
        error.textContent = v.message.charAt(0).toUpperCase() + v.message.slice(1);
        error.hidden = false;
        return;
      }
      finish(v);
    });
    cancel.addEventListener("click", () => finish(null));
    if (alt) extra[0].addEventListener("click", () => finish(alt.value));
    dlg.addEventListener("cancel", (e) => { e.preventDefault(); finish(null); }); // Esc
    document.body.append(dlg);
    dlg.showModal();
    const first = fields.length && fields[0].control;
    if (first && first.focus) first.focus();
  });
}

/** A <select> of [value, text] options, `value` chosen. */
export function choice(label, options, value) {
  const sel = el("select", {}, ...options.map(([v, t]) => el("option", { value: v, textContent: t })));
  sel.setAttribute("aria-label", label);
  if (value !== undefined && value !== null) sel.value = String(value);
  return sel;
}

/** A number input (`value` may be "" for none). */
export function numberField(label, { min, max, step = "any", value = "" }) {
  const input = el("input", { type: "number", min, max, step, value: value ?? "" });
  input.setAttribute("aria-label", label);
  return input;
}

/** A text input. */
export function textField(label, value = "", maxLength = 64) {
  const input = el("input", { type: "text", value, maxLength });
  input.setAttribute("aria-label", label);
  return input;
}
