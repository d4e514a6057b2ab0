"""The real firmware in simavr: servo pulse widths on the pins, as the robot file maps them."""

from __future__ import annotations

import itertools

import pytest

from tests.support.emulator import expected, frames, servos
from tests.support.wire import ArmPort, check_report

pytestmark = pytest.mark.firmware

SERVOS = servos()
PINS = [s.pin for s in SERVOS]


def test_limp_after_reset_sends_no_pulses(emu, uno):
    frames(uno)
    assert emu.snapshot() == {}
    assert uno.status().state == "Limp"


def test_power_up_starts_the_pulses_at_the_given_pose(emu, uno):
    pose = [10, -20.5, 30, 40, -50, 60]
    assert uno.reply("P " + " ".join(map(str, pose))) == "ok"
    emu.wait_pulses(expected(pose))


@pytest.mark.parametrize(
    "pose",
    [
        [0, 0, 15, 30, 0, 45],  # every servo at its centre: 1500 us
        [90, 60, 90, 120, 90, 90],  # upper limits
        [-90, -60, -60, -60, -90, 0],  # lower limits
        [12.3, -45.6, 7.8, 90, -12.3, 22.5],
    ],
)
def test_each_commanded_angle_gives_the_expected_pulse(emu, uno, pose):
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    assert uno.reply("M " + " ".join(map(str, pose)) + " F180") == "ok"
    uno.wait_status(lambda s: s.state == "Idle", 8, "the move")
    got = emu.wait_pulses(expected(pose), tol=10)
    for pin, us in expected(pose).items():
        assert abs(got[pin] - us) <= 10


def test_status_report_agrees_with_the_pulses(emu, uno):
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    assert uno.reply("M 33.3 -12.1 44.4 -5 70 80 F90") == "ok"
    st = uno.wait_status(lambda s: s.state == "Idle", 8, "the move")
    emu.wait_pulses(expected(st.angles), tol=10)


def test_refused_and_corrupted_commands_move_nothing(emu, uno):
    pose = [5, 5, 5, 5, 5, 5]
    assert uno.reply("P " + " ".join(map(str, pose))) == "ok"
    before = emu.wait_pulses(expected(pose))
    for body in ("M 91 0 0 0 0", "M 0 0 0 0 0 91", "J 0 -61 0 0 0", "G 95"):
        assert uno.reply(body).startswith("error:4")
    uno.write(b"M 30 30 30 30 30*00\n")  # wrong checksum
    assert uno.replies() == ["error:3"]
    uno.write(b"M 30 30 30 30 30\n")  # no checksum
    assert uno.replies() == ["error:3"]
    frames(uno)
    after = emu.snapshot()
    assert all(abs(after[p] - before[p]) < 2.0 for p in PINS), (before, after)


def test_deadman_stops_the_servos_of_a_silent_jog(emu, uno):
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    assert uno.reply("F 20") == "ok"
    assert uno.reply("J 80 0 0 0 0") == "ok"
    st = uno.wait_status(lambda s: s.state == "Idle", 5, "the deadman")
    assert 0 < st.angles[0] < 40
    emu.wait_pulses(expected(st.angles), tol=10)
    frames(uno, 2)  # the frame in flight at the halt has gone out
    held = emu.snapshot()
    frames(uno, 6)
    assert abs(emu.snapshot()[PINS[0]] - held[PINS[0]]) < 2.0


def test_estop_holds_the_servos(emu, uno):
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    assert uno.reply("M 60 0 0 0 0 F30") == "ok"
    uno.wait_status(lambda s: s.angles[0] >= 10, 5, "motion")
    uno.write(b"!")
    st = uno.wait_status(lambda s: s.state == "Stop", 3, "Stop")
    emu.wait_pulses(expected(st.angles), tol=10)  # still pulsing, where it stopped
    frames(uno)
    assert abs(emu.snapshot()[PINS[0]] - expected(st.angles)[PINS[0]]) <= 10


def test_trim_shifts_the_pulse_and_survives_a_reset(emu, uno):
    assert uno.reply("$T 1 100") == "ok"
    assert uno.reply("$T 6 -150") == "ok"
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    emu.wait_pulses(expected([0, 0, 0, 0, 0, 45], (100, 0, 0, 0, 0, -150)))
    # reopen the port: the UNO resets, comes back limp, EEPROM kept
    closes, resets = emu.closes, emu.resets
    uno.close()
    emu.wait(lambda: emu.closes > closes, 5, "the bridge to see the port closed")
    port = ArmPort(emu.path)
    try:
        port.sync()
        emu.wait(lambda: emu.resets > resets, 5, "the reset on open")
        assert port.status().state == "Limp"
        info = [check_report(x) for x in port.send("$I")[:-1]]
        assert info[0].endswith("|EE:1]")
        settings = [check_report(x) for x in port.send("$S")[:-1]]
        assert "[SET|CH:1|MIN:-90|MAX:90|TRIM:100]" in settings
        frames(port)
        assert emu.snapshot() == {}  # limp again: no pulses since the reset
        assert port.reply("P 0 0 0 0 0 45") == "ok"
        emu.wait_pulses(expected([0, 0, 0, 0, 0, 45], (100, 0, 0, 0, 0, -150)))
    finally:
        port.close()


def test_pulses_clamp_to_the_servo_range(emu, uno):
    assert uno.reply("$T 1 200") == "ok"
    assert uno.reply("P 90 0 0 0 0 45") == "ok"
    got = emu.wait_pulses({PINS[0]: 2500.0}, tol=10)
    assert got[PINS[0]] <= 2510


def test_watchdog_runs_with_a_one_second_period(emu, uno):
    # WDTCSR: WDE (0x08) set, WDIE clear, WDP2|WDP1 (0x06) = 1 s; wdt_reset() keeps it quiet
    emu.wait(lambda: emu.wdtcsr == 0x0E, 5, "the watchdog to be enabled")
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    frames(uno, 60)  # well over a second of simulated time: the loop keeps feeding it
    assert uno.status().state == "Idle"  # a watchdog reset would have left it Limp


def test_a_trim_change_reaches_the_servo_at_most_2_deg_per_frame(emu, uno):
    """Issue 13 item 2: a trim eases in on the pulses at no more than 2 deg per 20 ms frame,
    the gripper too (7/8 of its 180 deg/s VMAX would be 3.1 deg per frame)."""
    assert uno.reply("P 0 0 0 0 0 45") == "ok"
    emu.wait_pulses(expected([0, 0, 0, 0, 0, 45]))
    grip = PINS[5]
    start = len(emu.pulse_log)
    assert uno.reply("$T 6 -200") == "ok"
    want = expected([0, 0, 0, 0, 0, 45], (0, 0, 0, 0, 0, -200))[grip]
    emu.wait_pulses({grip: want}, tol=3)  # the bridge measures within ~2 us
    with emu._cond:
        log = [(us, ms) for pin, us, ms in emu.pulse_log[start:] if pin == grip]
    two_deg = 2 * abs(servos()[5].us_per_deg)
    steps = [(abs(b - a), mb - ma) for (a, ma), (b, mb) in itertools.pairwise(log)]
    assert len(steps) >= 8, log  # eased over many frames, not at once
    for d_us, d_ms in steps:
        frames_between = max(1, round(d_ms / 20))
        assert d_us <= two_deg * frames_between + 1.0, (d_us, d_ms, log)
