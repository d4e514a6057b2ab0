"""A new step type is its class and nothing else: a toy type registered here is validated
(with the registry's words for what is allowed), stored in SQLite and read back, planned on
the program's timeline, exported to the stand-alone script with the client method it brings,
and that script replays it against a real server."""

from __future__ import annotations

import subprocess
import sys
from typing import ClassVar, Literal

import pytest
from pydantic import Field

from app.server import steps
from app.server.script_export import program_script
from app.server.settings import Settings
from app.server.steps import Step, StepInvalid
from app.server.store import Position, Program, Store
from app.server.timeline import program_timeline
from kinematics import default_robot


class DwellStep(Step):
    """Hold still ``seconds`` (the toy type: nothing outside this class knows it)."""

    type: Literal["dwell"]
    seconds: float = Field(ge=0, le=10, allow_inf_nan=False)

    SCRIPT_METHODS: ClassVar[str] = """
    def dwell(self, seconds):
        print("dwell %g s" % seconds, flush=True)
        time.sleep(seconds)
"""

    async def run(self, ctx) -> None:
        await ctx.wait(self.seconds)

    def timeline(self, tl, n: int) -> None:
        tl.hold(self.seconds)

    def script(self, ctx) -> list[str]:
        return [f"arm.dwell({self.seconds:g})"]


@pytest.fixture
def dwell():
    steps.register(DwellStep)
    yield DwellStep
    steps.unregister(DwellStep)


def test_validated_with_what_is_allowed(dwell):
    step = Step.from_dict({"type": "dwell", "seconds": 0.25})
    assert isinstance(step, dwell) and step.to_dict() == {"type": "dwell", "seconds": 0.25}
    with pytest.raises(StepInvalid) as err:
        Step.from_dict({"type": "dwell", "seconds": 11}, "step 2")
    assert err.value.message == "step 2: seconds 11 is outside 0..10"
    assert err.value.allowed == {"seconds": [0, 10]}
    with pytest.raises(StepInvalid) as err:
        Step.from_dict({"type": "nap"})
    assert "dwell" in err.value.allowed["type"]


def test_gone_once_unregistered():
    with pytest.raises(StepInvalid) as err:
        Step.from_dict({"type": "dwell", "seconds": 1})
    assert "dwell" not in err.value.allowed["type"]


def test_stored_and_read_back(dwell, tmp_path):
    store = Store(tmp_path)
    try:
        saved = store.save_program("d", [{"type": "dwell", "seconds": 1.5}])
        again = store.get_program(saved.id)
        assert again.steps == [DwellStep(type="dwell", seconds=1.5)]
        assert store.export_data()["programs"][0]["steps"] == [{"type": "dwell", "seconds": 1.5}]
    finally:
        store.close()


def test_planned_on_the_timeline(dwell):
    robot = default_robot()
    program = [
        Step.from_dict({"type": "wait", "seconds": 0.5}),
        Step.from_dict({"type": "dwell", "seconds": 2}),
    ]
    start = (list(robot.home), robot.gripper.home_deg, 100.0)
    plan = program_timeline(robot, program, {}, *start, Settings())
    assert plan["complete"], plan["problems"]
    assert plan["steps"][1] == {"n": 2, "type": "dwell", "t0": 0.5, "t1": 2.5}
    assert plan["duration"] == pytest.approx(2.5)


def _script(dwell_s: float) -> str:
    prog = Program(1, "toy", 1, [Step.from_dict({"type": "dwell", "seconds": dwell_s})])
    return program_script(prog, {1: Position(1, "a", [0.0] * 5, None, 1)})


def test_exported_with_its_client_method(dwell):
    text = _script(0.5)
    assert "    arm.dwell(0.5)\n" in text
    assert "    def dwell(self, seconds):\n" in text
    compile(text, "toy.py", "exec")


def test_the_script_replays_it_against_a_real_server(dwell, server, tmp_path):
    path = tmp_path / "toy.py"
    path.write_text(_script(0.2))
    out = subprocess.run(
        [sys.executable, "-I", "-S", str(path), "--url", server.url, "--loops", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert "dwell 0.2 s" in out.stdout and "toy: done" in out.stdout, out.stdout
