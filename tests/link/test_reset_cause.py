"""Issue 10 item 4 on the link side: the banner's reset cause, from the simulated arm through
the driver (an older firmware's banner without one still works), and the simulated arm's
P-while-powered and trim easing (items 3), which match the firmware."""

from __future__ import annotations

import pytest

from app.link import protocol as p
from app.link.crc import with_crc
from app.link.sim import SimArm
from tests.support.link_harness import Harness, run_with_link


def test_banner_reset_cause_is_parsed_and_old_banners_still_count() -> None:
    assert p.banner_reset_cause("[ARMPENDANT 1 firmware 0.1.0|RST:watchdog]") == "watchdog"
    assert p.banner_reset_cause("[ARMPENDANT 1 firmware 0.1.0|RST:brown-out]") == "brown-out"
    old = "[ARMPENDANT 1 firmware 0.1.0]"
    assert p.is_banner(old) and p.banner_reset_cause(old) is None
    assert p.banner_reset_cause("[ARMPENDANT 1 firmware 0.2.0|RST:cosmic-ray]") is None
    assert p.banner_reset_cause("[INFO|RST:watchdog]") is None
    assert p.restart_words("watchdog") == "the arm's controller restarted itself: watchdog"
    assert "unknown" in p.restart_words(None)


def test_sim_banner_says_power_on_and_a_reboot_can_say_watchdog() -> None:
    arm = SimArm()
    assert p.banner_reset_cause(arm.banner().rpartition("*")[0]) == "power-on"
    arm.reboot("watchdog")
    assert p.banner_reset_cause(arm.banner().rpartition("*")[0]) == "watchdog"
    with pytest.raises(ValueError, match="reset cause"):
        arm.reboot("gremlins")


def test_a_restart_under_the_link_is_reported_with_its_cause() -> None:
    async def body(h: Harness) -> None:
        assert h.link.reset_cause == "power-on"
        assert h.link.take_restart() is None
        h.arm.reboot("watchdog")
        await h.reconnected()
        restarted = [e.message for e in h.events if e.kind == "restarted"]
        assert restarted == ["watchdog"], h.events
        lost = [e.message for e in h.events if e.kind == "lost"]
        assert any("watchdog" in m for m in lost), lost
        assert h.link.take_restart() == "watchdog"
        assert h.link.take_restart() is None  # reported once
        assert h.link.status.state == "Limp"

    run_with_link(body)


def framed(body: str) -> bytes:
    return with_crc(body).encode()


def _pulse_steps(arm: SimArm, seconds: float, dt: float = 0.02) -> list[list[int]]:
    steps, prev = [], arm.pulses_us()
    for _ in range(round(seconds / dt)):
        arm.tick(dt)
        now = arm.pulses_us()
        steps.append([abs(a - b) for a, b in zip(now, prev, strict=True)])
        prev = now
    return steps


def test_sim_p_while_powered_moves_and_trims_ease_within_the_speed_limit() -> None:
    arm = SimArm()
    assert arm.execute(framed("P 0 0 0 0 0 45")) == ["ok"]
    assert arm.execute(framed("P 70 -40 60 90 -80 90")) == ["ok"]
    assert arm.state == "Move" and arm.current == [0, 0, 0, 0, 0, 45]
    limit = [c.max_speed_dps * c.servo.us_per_deg * 0.02 + 1 for c in arm.channels]
    for step in _pulse_steps(arm, 3.5):
        assert all(s <= lim for s, lim in zip(step, limit, strict=True)), step
    assert arm.state == "Idle" and arm.current == [70, -40, 60, 90, -80, 90]
    before = arm.pulses_us()
    steps = []
    for t in ("$T 1 200", "$T 6 -200"):  # one at a time: a trim easing refuses the next
        assert arm.execute(framed(t)) == ["ok"]
        steps += _pulse_steps(arm, 0.5)
    assert max(s[0] for s in steps) > limit[0] / 2  # easing, close to the limit
    for step in steps:
        assert all(s <= lim for s, lim in zip(step, limit, strict=True)), step
    after = arm.pulses_us()
    assert (after[0] - before[0], after[5] - before[5]) == (200, -200)
