"""``armpendant serve --serial <pty>`` driving the real firmware in simavr end to end:
REST request -> server -> ArmLink -> UART -> firmware -> servo pulses on the pins."""

from __future__ import annotations

import pytest

from tests.support.emulator import running, servos
from tests.support.server import confirmed_client, start_server, wait_for

pytestmark = pytest.mark.firmware

SERVOS = servos()


def expected(joints, gripper) -> dict[int, float]:
    return {s.pin: s.pulse_us(q) for s, q in zip(SERVOS, [*joints, gripper], strict=True)}


@pytest.fixture(scope="module")
def emu(emulation_build):
    """One emulated UNO and one server for the module (a server takes seconds to start)."""
    with running(*emulation_build) as e:
        yield e


@pytest.fixture(scope="module")
def served(emu, tmp_path_factory):
    srv = start_server(tmp_path_factory.mktemp("serve-fw"), serial=emu.path, timeout=30)
    try:
        yield srv
    finally:
        srv.stop()


def test_server_moves_the_emulated_arm(emu, served):
    st = served.state()
    assert st["link"]["status"] == "connected"
    assert "armpendant-uno" in st["link"]["firmware"]
    c = confirmed_client(served)
    target = [20.0, -10.0, 30.0, 10.0, 5.0]
    r = c.post("/move", json={"joints": target, "gripper": 60, "speed_percent": 100})
    assert r.status_code == 200, r.text

    last = {}

    def arrived():
        s = last["state"] = served.state()
        near = all(abs(a - b) < 0.05 for a, b in zip(s["joints"], target, strict=True))
        return s["mode"] == "idle" and near and s

    try:
        s = wait_for(arrived, timeout=15, what="the arm to arrive")
    except AssertionError as exc:
        exc.add_note(
            f"last state: {last.get('state')}; bridge saw {emu.resets} opens, "
            f"{emu.closes} closes; server log tail: {served.output()[-1500:]}"
        )
        raise
    # the gripper's G may be cut short by the firmware's deadman when the server's J stream
    # ends first (see the report); the pulses must agree with what the server shows
    emu.wait_pulses(expected(target, s["gripper"]), tol=10, timeout=15)
    assert abs(s["gripper"] - 60) <= 3


def test_server_refuses_out_of_limit_and_nothing_moves(emu, served):
    c = confirmed_client(served)

    def settled():  # the server's idle pose and the firmware's pulses agree
        s = served.state()
        want = expected(s["joints"], s["gripper"])
        pulses = emu.snapshot()
        agree = all(p in pulses and abs(pulses[p] - us) <= 10 for p, us in want.items())
        return s["mode"] == "idle" and agree and (s, pulses)

    home, before = wait_for(settled, timeout=15, what="server and pulses to agree")
    r = c.post("/move", json={"joints": [0, 0, 95, 0, 0], "kind": "joint"})
    assert r.status_code >= 400
    assert r.json()["error"]["code"] in ("joint_limit", "validation")
    s = served.state()
    assert s["target"] == home["target"]
    after = emu.snapshot()
    assert all(abs(after[p] - before[p]) < 2.0 for p in before)


def test_server_estop_reaches_the_firmware(emu, served):  # last: leaves the arm stopped
    c = confirmed_client(served)
    r = c.post("/move", json={"joints": [60, 0, 0, 0, 0], "speed_percent": 20})
    assert r.status_code == 200, r.text
    wait_for(lambda: served.state()["joints"][0] > 3, timeout=10, what="motion")
    assert c.post("/estop").status_code == 200
    wait_for(lambda: served.state()["estop"], timeout=5, what="estop")
    # the firmware halted where it was: the pose the server shows stops changing, and the
    # pulses on the pins settle on it
    seen = []

    def still():
        seen.append(served.state())
        return len(seen) > 1 and seen[-1]["joints"] == seen[-2]["joints"] and seen[-1]

    frozen = wait_for(still, timeout=10, interval=0.2, what="the pose to stop changing")
    emu.wait_pulses(expected(frozen["joints"], frozen["gripper"]), tol=10, timeout=15)
    assert frozen["joints"][0] < 60
