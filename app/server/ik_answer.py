"""The answer of ``POST /ik``: the IK's solutions, each marked with the keep-out zone it
would enter. No HTTP here: the compute pool's processes build it (``compute.ik_job``)."""

from __future__ import annotations

import numpy as np

from .errors import Refusal


def ik_answer(solve, position: list[float], kw: dict, guard=None) -> dict:
    """The IK's answer; with a keep-out ``guard``, per solution whether it would put a part
    of the arm in a zone (``keepout``: null or zone, part and message, in solution order)."""
    try:
        res = solve(np.asarray(position, float), **kw)
    except ValueError as exc:
        raise Refusal("validation", str(exc), status=422) from None
    out = {
        "reachable": bool(res.reachable),
        "solutions": [[float(v) for v in s] for s in res.solutions],
        "nearest_position": [float(v) for v in res.nearest_position],
        "message": getattr(res, "message", ""),
    }
    if guard is None:
        return out
    q_near = kw.get("q_near")
    marks = []
    for sol in res.solutions:
        if q_near is not None:
            hit = guard.entering(q_near, sol)
        else:
            hit = next(iter(guard.hits(sol)), None)
        if hit is None:
            marks.append(None)
        else:
            marks.append({"zone": hit.zone, "part": hit.part, "message": guard.words(hit)})
    out["keepout"] = marks
    out["clear"] = any(m is None for m in marks)
    if marks and marks[0] is not None:
        rest = "" if out["clear"] else " (every solution would)"
        words = f"the solution would enter a keep-out zone{rest}: {marks[0]['message']}"
        out["message"] = f"{out['message']}; {words}" if out["message"] else words
    return out
