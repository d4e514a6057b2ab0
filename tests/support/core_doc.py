"""The safety core's state diagram and its table of allowed events, generated from the code.

A seeded random walk drives the core (the toy robot of tests/support/safety_core.py, with
its keep-out zone) through every event it takes; the states are ``SafetyCore.phase``. Every
change of state is an edge of the diagram, named by the events that made it. In every state
reached, each request is tried on a copy of the core by the client in control, and the table
says what came back: allowed, or refused with its code (or both, and on what it depends).

    .venv/bin/python -m tests.support.core_doc          # print the generated part
    .venv/bin/python -m tests.support.core_doc --write  # write it into docs/safety-core.md

tests/server/test_safety_doc.py checks that the doc holds what this generates.
"""

from __future__ import annotations

import copy
import random
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from app.server.safety_core import PHASES, Kind, Refuse, SafetyCore, Ticket, refusal
from tests.support.safety_core import LinePath, Spec, make_core

DOC = Path(__file__).resolve().parents[2] / "docs" / "safety-core.md"
BEGIN, END = "<!-- generated: begin -->", "<!-- generated: end -->"
SEED, SEQUENCES, STEPS = 22, 1200, 25
RARE = {"E-stop": 0.25, "link lost": 0.25}  # weights (the others 1): a walk that mostly runs
PROBES_PER_STATE = 150
ANGLES = [(0, 0, 0, 0, 0, 45), (10, -20, 30, 0, 5, 60)]
TARGETS = [(30, -20, 10, 0, 0), (0, 0, 75, 0, 0)]


def _path(core: SafetyCore, q1) -> LinePath:
    return LinePath(core.q.copy(), np.asarray(q1, float), 0.3)


class _Walk:
    """One random sequence; ``t`` is the time passed in, ``ticket`` a plan under way."""

    def __init__(self, r: random.Random) -> None:
        self.r, self.core, self.t = r, make_core(deadman_s=0.5, zone=True), 0.0
        self.ticket: Ticket | None = None
        self.clearing = self.confirming = False

    def events(self) -> dict:
        c, r = self.core, self.r
        who = r.choice(["a", "b"])
        return {
            "link up": lambda: (
                c.link.value != "up"
                and c.link_up(
                    self.t,
                    arm_state=r.choice(["Idle", "Idle", "Limp", "Limp", "Stop"]),
                    angles=r.choice(ANGLES),
                    saved=(np.zeros(5), 45.0),
                )
            ),
            "link lost": lambda: c.link_down("lost"),
            "status": lambda: c.status(
                self.t, r.choice(["Idle", "Idle", "Move", "Stop", "Limp"]), r.choice(ANGLES)
            ),
            "E-stop": lambda: c.estop(self.t, "walk"),
            "reset": self._reset,
            "confirm": self._confirm,
            "move": lambda: c.begin(
                self.t,
                _path(c, r.choice(TARGETS)),
                kind=Kind.MOVE,
                client_id=who,
                program=r.random() < 0.3,
            ),
            "jog step": lambda: c.begin(
                self.t, _path(c, r.choice(TARGETS)), kind=Kind.STEP, client_id=who
            ),
            "jog start": lambda: c.jog_start(self.t, self.t, Spec(r.randrange(5), 1), who),
            "heartbeat": lambda: c.heartbeat(self.t, self.t, who),
            "jog stop": lambda: c.jog_stop(),
            "stop": lambda: c.stop(),
            "halt ack": lambda: c.halts and c.halt_done(),
            "plan": self._plan,
            "tick": lambda: c.tick(self.t),
            "setting": lambda: c.setting("$T 2 10", client_id=r.choice(["a", "b", None])),
            "setting answered": lambda: c.settings_pending and c.setting_done(),
            "program start": lambda: c.program_begin(),
            "program end": lambda: c.program_end(),
            "control": lambda: c.control(r.choice(["a", "b", None])),
            "gripper": lambda: c.gripper_request(30.0, 60.0, client_id=who),
        }

    def _two_step(self, flag: str, begin, done):
        """A request whose command goes out first and whose answer comes back later."""
        if not getattr(self, flag):
            setattr(self, flag, refusal(begin()) is None)
            return None
        setattr(self, flag, False)
        return done(self.t)

    def _reset(self):
        return self._two_step("clearing", self.core.reset_begin, self.core.reset_done)

    def _confirm(self):
        return self._two_step("confirming", self.core.confirm_begin, self.core.confirm_done)

    def _plan(self):
        c = self.core
        if self.ticket is None:
            ticket = c.plan_begin(client_id=c.owner)
            self.ticket = ticket if isinstance(ticket, Ticket) else None
            return None
        ticket, self.ticket = self.ticket, None
        c.plan_end()
        path = LinePath(ticket.q0, np.asarray(TARGETS[0], float), 0.3)
        return c.begin(self.t, path, kind=Kind.MOVE, client_id=c.owner or "a", ticket=ticket)


def _probes(core: SafetyCore) -> dict:
    me = core.owner
    return {
        "move": lambda c: c.check_motion(client_id=me),
        "jog": lambda c: c.jog_start(0.0, 0.0, Spec(0, 1), me),
        "gripper": lambda c: c.gripper_request(30.0, 60.0, client_id=me),
        "setting": lambda c: c.setting("$T 2 10", client_id=me),
        "reconnect setting": lambda c: c.setting("$T 2 10", client_id=None),
        "confirm": lambda c: c.confirm_begin(),
        "reset": lambda c: c.reset_begin(),
        "program": lambda c: c.program_begin(),
        "stop": lambda c: c.stop(),
        "E-stop": lambda c: c.estop(0.0),
    }


def explore() -> tuple[dict, dict]:
    """(edges: (from, to) -> events, table: (state, request) -> outcomes)."""
    edges: dict[tuple[str, str], set[str]] = defaultdict(set)
    table: dict[tuple[str, str], set[str]] = defaultdict(set)
    r = random.Random(SEED)
    probed: dict[str, int] = defaultdict(int)
    for _ in range(SEQUENCES):
        walk = _Walk(r)
        if r.random() < 0.7:  # most walks start connected and confirmed, where things move
            walk.events()["link up"]()
            walk._confirm()
            walk._confirm()
        for _ in range(STEPS):
            walk.t += r.choice([0.004, 0.02, 0.2, 0.6])
            events = sorted(walk.events().items())
            name, event = r.choices(events, [RARE.get(n, 1.0) for n, _ in events])[0]
            before = walk.core.phase
            event()
            after = walk.core.phase
            if after != before:
                edges[(before, after)].add(name)
            core = walk.core
            if core.owner is None or probed[after] >= PROBES_PER_STATE:
                continue  # the table is for the client in control
            probed[after] += 1
            for req, probe in _probes(core).items():
                out = probe(copy.deepcopy(core))
                refused = refusal(out) if isinstance(out, list) else None
                table[(after, req)].add(refused.code if isinstance(refused, Refuse) else "yes")
    return edges, table


def render() -> str:
    edges, table = explore()
    lines = ["```mermaid", "stateDiagram-v2", "    [*] --> link-down"]
    order = sorted(edges.items(), key=lambda kv: (PHASES.index(kv[0][0]), PHASES.index(kv[0][1])))
    for (a, b), names in order:
        lines.append(f"    {a} --> {b}: {', '.join(sorted(names))}")
    lines += ["```", ""]
    reqs = list(_probes(make_core()).keys())
    lines.append("| state | " + " | ".join(reqs) + " |")
    lines.append("|---" * (len(reqs) + 1) + "|")
    for state in PHASES:
        cells = []
        for req in reqs:
            seen = table.get((state, req))
            if not seen:
                cells.append("-")
            elif seen == {"yes"}:
                cells.append("yes")
            else:
                codes = sorted(seen - {"yes"})
                cells.append(("depends: " if "yes" in seen else "no: ") + ", ".join(codes))
        lines.append(f"| {state} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def doc_part(text: str) -> str:
    return text[text.index(BEGIN) + len(BEGIN) : text.index(END)].strip("\n") + "\n"


def main() -> int:
    part = render()
    if "--write" in sys.argv:
        text = DOC.read_text()
        i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
        DOC.write_text(text[:i] + "\n" + part + text[j:])
    else:
        print(part)
    return 0


if __name__ == "__main__":
    sys.exit(main())
