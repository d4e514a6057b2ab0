"""Pause is an event of the program, never its failure (issue 27 item 2), on a real server with
the simulated arm. A program of three moves (the middle one a straight line), a wait and a
gripper step is paused at every moment of it: while each step runs (found from the server's
own state stream) and, in races of Resume against Pause, while the straight line is being
planned. Every pause ends with the program paused (never ``failed``) and Resume runs it to
``done``. The server uses its pure-Python kinematics here, so a line's plan takes tens of ms
(as a cold plan did when the fault was seen) and a pause can land inside it; that it did is
the server's own word: its ``program_paused`` event names what the pause cut short."""

from __future__ import annotations

import pytest

from tests.support.server import WsClient, wait_for
from tests.support.teach import program_client

P1 = [10.0, 20.0, 30.0, 0.0, 20.0]
P2 = [-25.0, 30.0, 20.0, 0.0, 30.0]
P3 = [-20.0, 10.0, 40.0, 0.0, 10.0]
RACES = 40


@pytest.fixture
def pendant(server_factory, monkeypatch):
    monkeypatch.setenv("ARMPENDANT_PURE_KINEMATICS", "1")  # slow plans: a window to land in
    srv = server_factory()
    with program_client(srv, "pauser") as arm:
        ws = WsClient(srv, "watcher")
        try:
            yield arm, ws
        finally:
            ws.ws.close()


def _program(arm) -> dict:
    a, b, c = (arm.teach(f"pause-{i}", joints=q)["id"] for i, q in enumerate((P1, P2, P3)))
    steps = [
        {"type": "move", "position_id": a, "speed_percent": 100},
        {"type": "wait", "seconds": 0.3},
        {"type": "gripper", "angle": 20},
        {"type": "move", "position_id": b, "kind": "linear", "speed_percent": 100},
        {"type": "move", "position_id": c, "speed_percent": 100},
    ]
    return arm.create_program("three moves", steps)


def _state(ws: WsClient, pred, since: int, what: str, timeout: float = 30) -> dict:
    return ws.wait(lambda m: m.get("type") == "state" and pred(m), timeout, since, what)


def _paused_at(ws: WsClient, since: int, step: int | None = None) -> dict:
    def paused(m: dict) -> bool:
        p = m["program"]
        return (
            bool(p)
            and p["state"] == "paused"
            and m["mode"] == "paused"
            and (step is None or p["step"] == step)
        )

    return _state(ws, paused, since, f"the program paused at step {step or 'any'}")


def _events(ws: WsClient, since: int, name: str) -> list[dict]:
    with ws.cond:
        return [m for m in ws.messages[since:] if m.get("event") == name]


def _gripper_at(arm, angle: float) -> bool:
    s = arm.state()
    return s["mode"] == "idle" and abs(s["gripper"] - angle) < 0.5


def _resume_to_done(arm, ws: WsClient) -> None:
    since = ws.mark()
    arm.resume_program()
    done = ws.wait(lambda m: m.get("event") == "program_done", 60, since, "program_done")
    assert done["result"]["result"] == "done", done
    assert arm.program_status()["last"]["result"] == "done"


def test_a_pause_in_every_step_ends_paused_and_resume_runs_to_done(pendant):
    arm, ws = pendant
    prog = _program(arm)
    for step in range(1, 6):
        # the gripper away from the step's 20 deg, or after the first run step 3 would have
        # nothing to do and end between two state frames on a quiet machine
        arm.gripper(angle=60)
        wait_for(lambda: _gripper_at(arm, 60), 30, what="the gripper at 60 deg")
        since = ws.mark()
        arm.run_program(prog["id"])
        _state(ws, lambda m, s=step: bool(m["program"]) and m["program"]["step"] == s, since,
               f"step {step} running")  # fmt: skip
        arm.pause_program()
        _paused_at(ws, since)
        assert not _events(ws, since, "program_done"), _events(ws, since, "program_done")
        assert arm.program_status()["program"]["state"] == "paused"
        _resume_to_done(arm, ws)


def test_a_pause_while_the_line_is_planned_ends_paused_and_resume_runs_to_done(pendant):
    arm, ws = pendant
    prog = _program(arm)
    since = ws.mark()
    arm.run_program(prog["id"], paused=True)
    for step in (1, 2, 3):  # single-step to the straight line, paused before it
        arm.step_program()
        _paused_at(ws, since, step + 1)
        since = ws.mark()
    landed, cuts = 0, []
    for _ in range(RACES):
        since = ws.mark()
        arm.resume_program()
        arm.pause_program()  # right behind it: the line's plan is being solved
        _paused_at(ws, since)
        assert not _events(ws, since, "program_done"), _events(ws, since, "program_done")
        cut = [e["cut"] for e in _events(ws, since, "program_paused") if e["cut"]]
        cuts += cut
        landed += any("planned" in c for c in cut)
        if landed >= 3:
            break
    assert landed, f"no pause landed while the line was planned in {RACES} races: {cuts}"
    wait_for(lambda: arm.state()["mode"] == "paused", 10, what="still paused")
    _resume_to_done(arm, ws)
