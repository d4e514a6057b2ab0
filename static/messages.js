// Messages in a hobbyist's words, each gone when its cause is resolved.
//
// The API's refusals carry a stable code and a developer's message ("... then POST /confirm",
// "error:7"); the page shows its own words for the codes a person meets, and for the rest
// the server's text without request paths or protocol error numbers.

const ACTIONS = [
  [/POST \/reset\b/g, "tap Reset E-stop"],
  [/POST \/confirm\b/g, "tap Confirm pose"],
  [/POST \/program\/stop\b/g, "tap Stop in Programs"],
  [/POST \/control\b/g, "tap Take control"],
  [/\s*\(?(?:POST|GET|PUT|PATCH|DELETE) \/[\w/{}.-]*\)?/g, ""],
  [/\s*\(?error:\d+\)?:?/g, ""],
  [/\b(?:web|client)-[0-9a-f]{8,}\b/g, "another device"],
];

/** The server's text without request paths, error numbers or raw client ids. */
export function plain(text) {
  let t = String(text || "");
  for (const [re, by] of ACTIONS) t = t.replace(re, by);
  t = t.replace(/\(\s*\(/g, "(").replace(/\s+([,.;:)])/g, "$1").replace(/\s{2,}/g, " ").trim();
  return capital(t);
}

const capital = (t) => (t ? t[0].toUpperCase() + t.slice(1) : t);

const holder = (s) => (s && s.control && (s.control.owner_name || "another device")) || "another device";
const mine = (s, tag) => !!(s && s.control && s.control.owner && s.control.owner === tag);

/** code -> [words(state), resolved(state, myTag)] */
const KNOWN = {
  not_confirmed: [() => "Confirm the power-up pose first: check the arm is clear, then tap Confirm pose.",
    (s) => s.confirmed === true],
  estop_latched: [() => "The E-stop is on. When the arm is safe, tap Reset E-stop.", (s) => !s.estop],
  estop: [(s, m) => `E-stop: ${plain(m || "the arm stopped")}. When it is safe, tap Reset E-stop.`,
    (s) => !s.estop],
  not_in_control: [(s) => `${holder(s)} is using the arm. Tap Take control to use it from here.`,
    (s, tag) => mine(s, tag)],
  busy: [() => "The arm is still moving: wait for it to finish, or tap Stop.",
    (s) => s.mode === "idle"],
  link_down: [() => "The arm is not connected: check its USB cable and power.",
    (s) => s.link && s.link.status === "connected" && s.mode !== "fault"],
  network: [() => "Cannot reach the pendant server: is it still running? Retrying by itself.",
    (s, tag, online) => online],
  jog_stopped: [(s, m) => plain(m), (s, tag, online) => online],
};

/** A message to show for a refusal or failure: {text, resolved(state, tag, online)} */
export function describe(err, state) {
  const code = err && err.code;
  const msg = (err && err.message) || String(err || "");
  const known = KNOWN[code];
  if (known) return { text: capital(known[0](state || {}, msg)), resolved: known[1] };
  return { text: plain(msg), resolved: null };
}
