"""The "set speed" program step (issue 11 item 3): declared only in app/server/steps.py and
static/steps.js. Stored and checked like PUT /speed (1..100 %); run on the simulated arm through
a real server it changes the speed the arm moves at for the rest of the run; exported, the
script sets it too."""

from __future__ import annotations

import itertools

import pytest

from app.client import PendantError
from app.server.script_export import program_script
from app.server.steps import STEP_TYPES, Step
from app.server.store import Invalid, Program, Store
from tests.support.server import wait_for
from tests.support.teach import near, ready_client, wait_joints

_n = itertools.count()
HOME = [0.0, 0.0, 0.0, 0.0, 0.0]
FAR = [50.0, 25.0, 35.0, 10.0, -25.0]


def test_set_speed_is_a_registered_step_type():
    assert "set_speed" in STEP_TYPES
    step = Step.from_dict({"type": "set_speed", "percent": 25})
    assert step.to_dict() == {"type": "set_speed", "percent": 25.0}


@pytest.mark.parametrize("percent", [0, 0.5, 101, -5, "50", True, None, float("nan")])
def test_set_speed_out_of_range_is_refused_by_the_store(tmp_path, percent):
    store = Store(tmp_path)
    with pytest.raises(Invalid) as err:
        store.save_program(
            "p", [{"type": "wait", "seconds": 0}, {"type": "set_speed", "percent": percent}]
        )
    assert "step 2" in err.value.message and "percent" in err.value.message
    assert store.list_programs() == []
    store.close()


def test_set_speed_is_stored_exported_and_imported(tmp_path):
    src = Store(tmp_path / "a.db")
    a = src.add_position("a", HOME)
    steps = [
        {"type": "set_speed", "percent": 30},
        {"type": "move", "position_id": a.id, "kind": "joint"},
    ]
    src.save_program("slow", steps)
    src.close()
    src = Store(tmp_path / "a.db")  # reopened: read back from the file
    assert [s.to_dict() for s in src.find_program("slow").steps] == [
        {"type": "set_speed", "percent": 30.0},
        {"type": "move", "position_id": a.id, "kind": "joint"},
    ]
    data = src.export_data()
    assert data["programs"][0]["steps"][0] == {"type": "set_speed", "percent": 30.0}
    dst = Store(tmp_path / "b.db")
    assert dst.import_data(data)["programs"]["added"] == 1
    assert dst.find_program("slow").steps[0].to_dict() == {"type": "set_speed", "percent": 30.0}
    src.close()
    dst.close()


def test_set_speed_has_its_script_line():
    prog = Program(1, "slow", 1, [Step.from_dict({"type": "set_speed", "percent": 12.5})])
    assert "    arm.set_speed(12.5)\n" in program_script(prog, {})


# --- through the real server, on the simulated arm ----------------------------------------


@pytest.fixture
def arm(server):
    client = ready_client(server, "set-speed-test")
    client.set_speed(100)
    yield client
    if client.program_status()["program"]:
        client.stop_program()
    client.set_speed(100)  # the module's other tests share this server
    client.close()


def test_the_api_refuses_a_set_speed_outside_1_to_100(arm):
    for bad in (0, 101, "50"):
        with pytest.raises(PendantError) as err:
            arm.create_program(f"bad-speed-{next(_n)}", [{"type": "set_speed", "percent": bad}])
        assert (err.value.status, err.value.code) == (422, "validation")
        assert "percent" in err.value.message


def _run(arm, steps) -> dict:
    prog = arm.create_program(f"speed-{next(_n)}", steps)
    arm.run_program(prog["id"])

    def ended():
        status = arm.program_status()
        return status["last"] if status["program"] is None and status["last"] else None

    wait_for(lambda: arm.program_status()["program"] is not None or ended(), timeout=10,
             what="the program to start")  # fmt: skip
    last = wait_for(ended, timeout=90, interval=0.02, what="the program to end")
    assert last["id"] == prog["id"] and last["result"] == "done", last
    return last


def test_a_set_speed_step_changes_the_speed_the_arm_moves_at(arm):
    home = arm.teach(f"speed-home-{next(_n)}", joints=HOME)["id"]
    far = arm.teach(f"speed-far-{next(_n)}", joints=FAR)["id"]
    arm.move_joints(HOME, speed_percent=100)  # the first move after confirm is eased
    wait_joints(arm, HOME)
    arm.wait_idle()  # settled, not only there: a program move now is not refused as busy
    there_and_back = [
        {"type": "move", "position_id": far},
        {"type": "move", "position_id": home},
    ]
    fast = _run(arm, [{"type": "set_speed", "percent": 100}, *there_and_back])
    assert arm.state()["speed_percent"] == 100
    slow = _run(arm, [{"type": "set_speed", "percent": 20}, *there_and_back])
    # the server's own timestamps of each run: the same moves take far longer at 20 %
    fast_s = fast["finished"] - fast["started"]
    slow_s = slow["finished"] - slow["started"]
    assert slow_s > 2.5 * fast_s, (fast_s, slow_s)
    state = arm.state()
    assert state["speed_percent"] == 20  # it stays the override after the run, as by hand
    assert near(state["joints"], HOME)
    # from that step on only: the moves before the set-speed step run at the override the run
    # started with
    arm.set_speed(100)
    mixed = _run(arm, [*there_and_back, {"type": "set_speed", "percent": 20}])
    assert mixed["finished"] - mixed["started"] < slow_s / 2.5
    assert arm.state()["speed_percent"] == 20
