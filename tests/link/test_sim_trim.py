"""Issue 13 item 2 on the simulated arm: a servo horn mounted off centre (``mounting_error_deg``)
puts the real joint off the model until a trim takes it out; a trim change reaches the pulse
at no more than 2 deg per 20 ms frame on every channel (the gripper's VMAX would allow 3.1);
trims and limits set with ``$T`` / ``$L`` survive a reboot (they are the arm's EEPROM)."""

from __future__ import annotations

import pytest

from app.link.crc import with_crc
from app.link.sim import SimArm


def framed(body: str) -> bytes:
    return with_crc(body).encode()


def test_a_mounting_error_is_in_the_real_angle_until_a_trim_removes_it() -> None:
    arm = SimArm(mounting_error_deg=[3.0, -2.0, 0, 0, 0, 4.5])
    assert arm.real_angles() is None  # limp: nothing holds the joints
    assert arm.execute(framed("P 0 0 0 0 0 45")) == ["ok"]
    real = arm.real_angles()
    assert real is not None
    assert real[0] == pytest.approx(3.0, abs=0.06) and real[1] == pytest.approx(-2.0, abs=0.06)
    us_per_deg = arm.channels[0].servo.us_per_deg
    for ch, err in ((1, 3.0), (2, -2.0), (6, 4.5)):
        sense = arm.channels[ch - 1].servo.sense
        assert arm.execute(framed(f"$T {ch} {round(-err * sense * us_per_deg)}")) == ["ok"]
        for _ in range(10):  # one at a time: the next trim waits for this one to ease in
            arm.tick(0.02)
    real = arm.real_angles()
    assert real is not None
    for want, got in zip(arm.current, real, strict=True):
        assert got == pytest.approx(want, abs=0.06)  # within one microsecond of the pulse


@pytest.mark.parametrize("ch", [1, 4, 6])
def test_a_trim_change_moves_the_pulse_at_most_2_deg_per_frame(ch: int) -> None:
    arm = SimArm()
    assert arm.execute(framed("P 0 0 0 0 0 45")) == ["ok"]
    assert arm.execute(framed(f"$T {ch} -200")) == ["ok"]
    us_per_deg = abs(arm.channels[ch - 1].servo.us_per_deg)
    prev, steps = arm.pulses_us()[ch - 1], []
    for _ in range(30):
        arm.tick(0.02)
        now = arm.pulses_us()[ch - 1]
        steps.append(abs(now - prev))
        prev = now
    assert arm.trim_now[ch - 1] == -200
    assert max(steps) <= 2 * us_per_deg + 1  # +1: whole-microsecond rounding of the pulse
    assert max(steps) > 1.5 * us_per_deg  # eased close to the cap, not crawling


def test_trims_and_limits_survive_a_reboot() -> None:
    arm = SimArm()
    assert arm.execute(framed("$T 2 -37")) == ["ok"]
    assert arm.execute(framed("$L 3 -20 45")) == ["ok"]
    arm.reboot("reset-pin")
    assert arm.trims[1] == -37
    assert arm.limits[2] == (-20, 45)
    assert arm.execute(framed("P 0 0 0 0 0 45")) == ["ok"]
    assert arm.execute(framed("M 0 0 50 0 0")) == ["error:4 ch3"]


def test_servo_settings_are_refused_while_latched_or_moving_as_the_firmware_does() -> None:
    """Issue 22: $T, $L and $E are motion: error:7 latched, error:12 while anything moves (a
    trim still easing too); the pulses do not change; an E-stop mid-easing keeps the trim
    reached (nothing eases in after $X)."""
    arm = SimArm()
    assert arm.execute(framed("$T 2 30")) == ["ok"]  # limp: at once, nothing pulses
    assert arm.execute(framed("P 0 0 0 0 0 45")) == ["ok"]
    assert arm.execute(framed("M 60 0 0 0 0")) == ["ok"]
    arm.tick(0.02)
    before = arm.pulses_us()[1]
    for line in ("$T 2 150", "$L 2 -30 30", "$E"):
        assert arm.execute(framed(line)) == ["error:12"], line
    for _ in range(150):
        arm.tick(0.02)
    assert arm.state == "Idle" and arm.pulses_us()[1] == before
    assert arm.execute(framed("$T 2 150")) == ["ok"]
    assert arm.execute(framed("$T 3 10")) == ["error:12"]  # the first one is still easing
    arm.tick(0.02)
    arm.tick(0.02)
    arm.receive(b"!")
    reached = arm.trim_now[1]
    assert 30 < reached < 150 and arm.trims[1] == reached  # the easing ended where it was
    held = arm.pulses_us()
    for line in ("$T 2 150", "$L 2 -30 30", "$E"):
        assert arm.execute(framed(line)) == ["error:7"], line
    assert arm.execute(framed("$X")) == ["ok"]
    for _ in range(50):
        arm.tick(0.02)
    assert arm.pulses_us() == held  # nothing was queued behind the latch
