"""Issue 22 item 3 on the real firmware in simavr: settings that move a servo are motion.

`$T` (trim), `$L` (limits) and `$E` (defaults) are refused with `error:7` while the E-stop is
latched and with `error:12` while anything moves (a move, a jog, the gripper), and then no
servo's pulse width changes, then or after the latch is cleared; the same trim sent at rest is
accepted and eased in. Item 2: a trim eases only at rest (a move that starts meanwhile pauses
it) and an E-stop ends an easing where it is, so nothing eases in after `$X`. Measured from
the pulse widths the bridge records."""

from __future__ import annotations

import pytest

from app.link.channels import load_channels
from tests.support.emulator import ROBOT, Emulator, expected, frames
from tests.support.wire import ArmPort, check_report

pytestmark = pytest.mark.firmware

CHANNELS = load_channels(ROBOT)
PINS = [c.servo.pin for c in CHANNELS]
HOME = [0, 0, 0, 0, 0, 45]
JITTER_US = 1.0  # a held width wobbles by a few tenths of a us with interrupt latency
EARLIER = (0, 0, 40, 0, 0, 0)  # a trim on channel 3 set at rest beforehand: what $E would undo
SERVO_SETTINGS = ("$T 2 150", "$L 2 -30 30", "$E")


def powered_with_a_trim(emu: Emulator, port: ArmPort) -> None:
    """Powered at HOME with channel 3 trimmed by 40 us, eased in and at rest."""
    assert port.reply("P " + " ".join(map(str, HOME))) == "ok"
    assert port.reply("$T 3 40") == "ok"
    emu.wait_pulses(expected(HOME, EARLIER), tol=3)
    frames(port, 2)  # the last microsecond of the easing (the bridge measures within ~2 us)


def settings_lines(port: ArmPort) -> list[str]:
    return [check_report(x) for x in port.send("$S")[:-1]]


def drift(emu: Emulator, mark: int, held: dict[int, float]) -> dict[int, float]:
    """The largest change of each pin's width since ``mark`` from its width in ``held``."""
    return {
        pin: max((abs(us - held[pin]) for us, _ in emu.pulses_since(mark, pin)), default=0.0)
        for pin in PINS
    }


def trim_eased_in(emu: Emulator, port: ArmPort, pose) -> tuple[int, int]:
    """`$T 2 150` at rest: accepted, and the shoulder's pulse eases to its trimmed width over
    several frames. Returns (pulse changes recorded, sim ms from the first to the last)."""
    mark = emu.mark()
    assert port.reply("$T 2 150") == "ok"
    emu.wait_pulses(expected(pose, (0, 150, 40, 0, 0, 0)), tol=3)
    steps = emu.pulses_since(mark, PINS[1])
    assert len(steps) >= 5, steps  # eased over frames, not in one jump
    assert "[SET|CH:2|MIN:-60|MAX:60|TRIM:150]" in settings_lines(port)
    return len(steps), steps[-1][1] - steps[0][1]


def test_servo_settings_are_refused_while_latched_and_nothing_moves_then_or_after_x(emu, uno):
    powered_with_a_trim(emu, uno)
    assert uno.reply("M 30 0 0 0 0") == "ok"  # the base under way when the E-stop comes
    emu.wait(lambda: emu.pulses.get(PINS[0], 0) > CHANNELS[0].servo.pulse_us(5), 5, "the move")
    uno.write(b"!")
    st = uno.wait_status(lambda s: s.state == "Stop", 5, "Stop")
    frames(uno, 2)  # the E-stop holds every pulse within a frame (test_emulated_safety)
    held, mark = emu.snapshot(), emu.mark()
    before = settings_lines(uno)
    for line in SERVO_SETTINGS:
        assert uno.reply(line) == "error:7", line
    frames(uno, 15)  # 300 ms of servo frames
    latched = drift(emu, mark, held)
    assert settings_lines(uno) == before  # nothing saved: trims, limits, EEPROM flag
    assert uno.reply("$X") == "ok"
    frames(uno, 25)  # 500 ms after the latch is cleared: nothing was queued behind it
    after_x = drift(emu, mark, held)
    print(
        f"latched: {', '.join(SERVO_SETTINGS)} refused; largest pulse change "
        f"{max(latched.values()):.2f} us while latched, {max(after_x.values()):.2f} us "
        "500 ms after $X"
    )
    assert max(latched.values()) <= JITTER_US, latched
    assert max(after_x.values()) <= JITTER_US, after_x
    n, ms = trim_eased_in(emu, uno, st.angles)
    print(f"the same $T 2 150 at rest: eased in over {n} pulse changes in {ms} ms")


MOVERS = {
    "the base moving (M)": ("M 60 0 0 0 0", 0),
    "a jog (J)": ("J 20 0 0 0 0", 0),
    "the gripper (G)": ("G 0", 5),
}


@pytest.mark.parametrize("mover", list(MOVERS))
def test_servo_settings_are_refused_while_anything_moves_and_no_pulse_changes(emu, uno, mover):
    line, ch = MOVERS[mover]
    powered_with_a_trim(emu, uno)
    held = emu.snapshot()
    assert uno.reply(line) == "ok"
    moving = CHANNELS[ch].servo.pulse_us(HOME[ch] + (5 if ch == 0 else -5))
    emu.wait(
        lambda: (
            abs(emu.pulses.get(PINS[ch], 0) - held[PINS[ch]]) > abs(moving - held[PINS[ch]]) - 1
        ),
        5,
        f"{mover} under way",
    )
    mark = emu.mark()
    before = settings_lines(uno)
    for cmd in SERVO_SETTINGS:
        assert uno.reply(cmd) == "error:12", (mover, cmd)
    assert settings_lines(uno) == before
    assert uno.reply("F 30") == "ok"  # the speed moves no servo: answered while moving
    st = uno.wait_status(lambda s: s.state == "Idle", 10, "the motion to end")
    frames(uno, 10)  # 200 ms at rest: a trim accepted by mistake would ease in here
    still = [p for i, p in enumerate(PINS) if i != ch]  # the channels nobody moved
    change = drift(emu, mark, held)
    worst = max(change[p] for p in still)
    print(
        f"{mover}: {', '.join(SERVO_SETTINGS)} refused; largest change of a pulse nobody "
        f"moved {worst:.2f} us (the shoulder's {change[PINS[1]]:.2f} us)"
    )
    assert worst <= JITTER_US, change
    n, ms = trim_eased_in(emu, uno, st.angles)
    print(f"the same $T 2 150 at rest: eased in over {n} pulse changes in {ms} ms")


def start_easing(emu: Emulator, port: ArmPort) -> float:
    """At rest, `$T 2 200` (228 ms of easing); returns the shoulder's untrimmed width once its
    pulse is on its way (over 20 us)."""
    powered_with_a_trim(emu, port)
    base = emu.snapshot()[PINS[1]]
    assert port.reply("$T 2 200") == "ok"
    emu.wait(lambda: emu.pulses[PINS[1]] - base > 20, 5, "the trim easing")
    return base


def test_an_estop_ends_a_trim_easing_where_it_is_and_nothing_eases_in_after_x(emu, uno):
    start_easing(emu, uno)
    uno.write(b"!")  # while it eases
    uno.wait_status(lambda s: s.state == "Stop", 5, "Stop")
    frames(uno, 2)  # held within a frame of the byte
    held, mark = emu.snapshot(), emu.mark()
    (ch2,) = [s for s in settings_lines(uno) if s.startswith("[SET|CH:2|")]
    assert uno.reply("$X") == "ok"
    frames(uno, 25)
    change = drift(emu, mark, held)
    trim2 = int(ch2.rsplit("TRIM:", 1)[1].rstrip("]"))
    print(
        f"E-stop mid-easing: the shoulder's trim kept at {trim2} us (of 200); largest pulse "
        f"change in 500 ms after $X {max(change.values()):.2f} us"
    )
    assert 20 <= trim2 < 200  # the trim reached is the trim now, saved
    assert max(change.values()) <= JITTER_US, change
    want = expected(HOME, (0, trim2, 40, 0, 0, 0))
    assert abs(held[PINS[1]] - want[PINS[1]]) <= 3  # and it is what the servo gets


def test_a_move_started_while_a_trim_eases_pauses_it_until_the_move_ends(emu, uno):
    base = start_easing(emu, uno)
    assert uno.reply("M 30 0 0 0 0") == "ok"  # 1 s at the sticky 30 deg/s
    emu.wait(lambda: emu.pulses[PINS[0]] > CHANNELS[0].servo.pulse_us(3), 5, "the move")
    # wait out whatever easing step was in flight when M arrived (a frame or two)
    frames(uno, 2)
    paused, mark = emu.snapshot()[PINS[1]], emu.mark()
    st = uno.wait_status(lambda s: s.state == "Idle", 10, "the move to end")
    during = emu.pulses_since(mark, PINS[1])
    end_ms = max(ms for _, ms in emu.pulses_since(mark, PINS[0]))  # the base's last change
    moved_during = max((abs(us - paused) for us, ms in during if ms < end_ms - 20), default=0.0)
    emu.wait_pulses(expected(st.angles, (0, 200, 40, 0, 0, 0)), tol=3)
    print(
        f"a move during an easing: the shoulder held within {moved_during:.2f} us while the "
        f"base moved, at {paused - base:.0f} of 200 us; the rest eased in after"
    )
    assert paused - base < 195  # the move came while it eased
    assert moved_during <= JITTER_US, during
