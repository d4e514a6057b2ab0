"""The page's layout at six sizes (issue 27 item 6): phone portrait 360x640 and 390x844, phone
landscape 844x390, tablet 768x1024, laptop 1366x820 and 1920x1080. In every tab, with the
confirm bar and a message showing: no label's text is squeezed or clipped (the issue's
"Gripper 45°" read "Gri" at 17 px), and every control can be scrolled to where the point at
its centre is the control itself, not the fixed E-STOP footer, a notice or anything else.
Measured from the page's own boxes (getBoundingClientRect, elementFromPoint)."""

from __future__ import annotations

import pytest

from tests.support.browser import HIDE_3D_VIEW

pytestmark = [pytest.mark.browser, pytest.mark.timeout(900)]

SIZES = [(360, 640), (390, 844), (844, 390), (768, 1024), (1366, 820), (1920, 1080)]
TABS = ["jog", "positions", "programs", "verify", "setup"]

PROBE = """() => {
  const bad = [];
  const shown = (el) => {
    if (el.closest("[hidden]")) return false;
    const shut = el.closest("details:not([open])");
    if (shut && !el.closest("summary")) return false;
    return getComputedStyle(el).visibility !== "hidden";
  };
  // a label: an element with its own words; its box must hold them
  for (const el of document.querySelectorAll(".controls *, .topbar *, .notices *")) {
    if (!shown(el) || ["SELECT", "OPTION", "INPUT", "TEXTAREA"].includes(el.tagName)) continue;
    const words = [...el.childNodes].some((n) => n.nodeType === 3 && n.textContent.trim());
    if (!words || getComputedStyle(el).display === "inline") continue;
    const parentShown = el.parentElement && el.parentElement.getBoundingClientRect().width > 0;
    if (el.scrollWidth > el.clientWidth + 1 && (el.clientWidth > 0 || parentShown)) {
      bad.push(`label squeezed: <${el.tagName.toLowerCase()}> "${el.textContent.trim()
        .slice(0, 30)}" ${el.clientWidth} px for ${el.scrollWidth} px`);
    }
  }
  // a control: some scroll position shows it with nothing over its centre
  const controls = ".controls button, .controls input:not([type=file]), .controls select," +
    " .controls summary, .topbar button, .notices button";
  for (const el of document.querySelectorAll(controls)) {
    if (!shown(el) || el.getBoundingClientRect().width === 0) continue;
    let hit = null, ok = false;
    for (const block of ["center", "start", "end", "nearest"]) {
      el.scrollIntoView({ block, inline: "nearest" });
      const r = el.getBoundingClientRect();
      hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
      ok = !!hit && (hit === el || el.contains(hit) ||
        (hit.tagName === "LABEL" && hit.contains(el)));
      if (ok) break;
    }
    if (!ok) {
      const name = (el.getAttribute("aria-label") || el.textContent).trim().slice(0, 30);
      const by = hit ? `<${hit.tagName.toLowerCase()}${hit.id ? "#" + hit.id : ""}` +
        `${hit.className ? "." + String(hit.className).split(" ")[0] : ""}>` : "nothing";
      bad.push(`control covered: "${name}" under ${by}`);
    }
  }
  return bad;
}"""


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_no_label_clipped_no_control_covered(browser, pendant, size):
    w, h = size
    with pendant.api("layout") as c:  # the arm (re)connects: its pose needs a Confirm
        c.post("/control", json={"action": "takeover"}).raise_for_status()
        c.post("/link/disconnect").raise_for_status()
        c.post("/link", json={"port": "sim"}).raise_for_status()
        c.post("/control", json={"action": "release"}).raise_for_status()
    touch = w < 1000
    ctx = browser.new_context(viewport={"width": w, "height": h}, has_touch=touch, is_mobile=touch)
    ctx.add_init_script(HIDE_3D_VIEW)
    try:
        page = ctx.new_page()
        page.goto(pendant.url + "/")
        page.wait_for_function(
            "document.getElementById('link-status').textContent.includes('connected')",
            timeout=60_000,
        )
        # the notices a new user meets: the confirm bar, and a refusal (a jog before it)
        page.locator("#confirm-bar").wait_for(state="visible", timeout=60_000)
        page.get_by_role("button", name="J1 Base plus").click()
        page.locator("#banner").wait_for(state="visible", timeout=30_000)
        problems = []
        for tab in TABS:
            page.click(f"[data-tab={tab}]", force=True)
            problems += [f"[{tab}] {p}" for p in page.evaluate(PROBE)]
        assert not problems, f"{w}x{h}:\n" + "\n".join(problems)
    finally:
        ctx.close()
