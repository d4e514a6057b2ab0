"""What a person does in the trim wizard, as a test helper: nudge a servo's trim by 10 us
steps, then 1 us steps, watching the real joint (the simulated arm's ``real_angles``) against
the model, until they agree."""

from __future__ import annotations

from collections.abc import Callable

from tests.support.server import wait_for


def real_error(sim, channel: int) -> float:
    """Real joint minus the model's angle (degrees) of ``channel`` (1..6)."""
    arm = sim.arm
    real = arm.real_angles()
    assert real is not None, "the arm is limp"
    return real[channel - 1] - arm.current[channel - 1]


def settled(sim, channel: int) -> bool:
    arm = sim.arm
    return arm.trim_now[channel - 1] == arm.trims[channel - 1]


def trim_until_it_matches(
    sim, channel: int, nudge: Callable[[int], None], max_nudges: int = 120
) -> int:
    """Nudge like a person: a direction tried, reversed if the gap grew; 10 us steps while
    the gap is over a degree, then 1 us. Returns the number of nudges."""
    us_per_deg = abs(sim.arm.channels[channel - 1].servo.us_per_deg)
    direction, n = 1, 0
    err = real_error(sim, channel)
    while abs(err) > 0.5 / us_per_deg and n < max_nudges:
        step = 10 if abs(err) > 1.0 else 1
        nudge(direction * step)
        n += 1
        wait_for(lambda: settled(sim, channel), 10, what=f"channel {channel}'s trim eased in")
        new = real_error(sim, channel)
        if abs(new) > abs(err):
            direction = -direction
        err = new
    return n
