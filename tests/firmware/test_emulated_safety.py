"""Issue 10 ("Safety on a real arm") on the real firmware in simavr, measured from the servo
pulse widths the bridge records in simulated time:

1. an E-stop `!` holds every servo within one servo frame (25 ms) of the byte reaching the AVR,
   whatever is queued or flooding the receive window;
2. the first pulse after a power-up `P` has the new width, at every arrival phase in the frame;
3. `P` while powered and `$T` never change a pulse faster than the channel's speed limit;
4. the banner says why the board started.

The helpers return their figures so the same measurement can be run against an older build.
"""

from __future__ import annotations

import contextlib
import itertools

import pytest

from app.link.channels import load_channels
from tests.support.emulator import ROBOT, Emulator, expected, frames
from tests.support.wire import BANNER, ArmPort, check_report, framed

pytestmark = pytest.mark.firmware

CHANNELS = load_channels(ROBOT)
PINS = [c.servo.pin for c in CHANNELS]
POWER_UP = [0, 0, 0, 0, 0, 45]
FRAME_MS = 20
ESTOP_BOUND_MS = 25  # one servo frame, plus slack for the bridge's whole-ms timestamps

# The floods of the issue, each sent in one write just before the `!`.
FLOODS = {
    "21 x $I": b"$I\n" * 21,  # exactly the 63-byte window the host may fill
    "$I + 60 empty lines + 5 ?": b"$I\n" + b"\n" * 60 + b"?" * 5,  # over the window
    "200 ?": b"?" * 200,
}


def body(cmd: str, pose) -> str:
    return cmd + " " + " ".join(map(str, pose))


def pulse_start_ms(entry: tuple[int, float, int]) -> float:
    """When a recorded pulse began: the bridge stamps its falling edge in whole ms."""
    _, us, end_ms = entry
    return end_ms - us / 1000


# ------------------------------------------------------------------ 1: E-stop under a flood

JITTER_US = 1.0  # a held width wobbles by a few tenths of a us with interrupt latency


def settled_since(log: list[tuple[int, float, int]], pin: int) -> float | None:
    """When ``pin`` last changed: the start of the first of the pulses that are all within
    JITTER_US of its final width (a held width is printed again whenever it wobbles by 0.5 us)."""
    mine = [e for e in log if e[0] == pin]
    if not mine:
        return None
    final = mine[-1][1]
    k = len(mine)
    while k > 0 and abs(mine[k - 1][1] - final) <= JITTER_US:
        k -= 1
    return pulse_start_ms(mine[k])


def estop_under_flood(emu: Emulator, port: ArmPort, flood: bytes) -> dict:
    """A 30 deg/s move, then ``flood`` + ``!`` in one write. Returns the `!` arrival (sim ms),
    the latest start of a changed pulse after it (ms after the byte, 0 if none) and the state
    seen afterwards."""
    assert port.reply(body("P", POWER_UP)) == "ok"
    emu.wait_pulses(expected(POWER_UP))
    assert port.reply("M 60 40 50 80 -60 80 F30") == "ok"  # every channel, 2.7 s at 30 deg/s
    moving_at = CHANNELS[3].servo.pulse_us(10)
    emu.wait(lambda: emu.pulses.get(PINS[3], 0) > moving_at, 5, "the move under way")
    seen = len(emu.estops_us)
    port.write(flood + b"!")
    bang_us = emu.wait(
        lambda: emu.estops_us[seen] if len(emu.estops_us) > seen else None, 5, "the ! byte"
    )
    bang_ms = bang_us / 1000
    try:
        st = port.wait_status(lambda s: s.state in ("Stop", "Idle"), 10, "Stop")
    except AssertionError:
        st = None
    port.sync(10)  # Ctrl-X: what is left of the flood is dropped, its replies read past
    frames(port, 15)  # 300 ms of servo frames in which nothing may change
    with emu._cond:
        log = list(emu.pulse_log)
    last, after = 0.0, []
    for pin in PINS:
        settled = settled_since(log, pin)
        if settled is not None and settled > bang_ms:
            last = max(last, settled - bang_ms)
        after += [e for e in log if e[0] == pin and pulse_start_ms(e) > bang_ms]
    return {"bang_ms": bang_ms, "last_change_ms": last, "after": after, "status": st}


@pytest.mark.parametrize("name", list(FLOODS))
def test_estop_holds_every_servo_within_a_frame_whatever_floods_in(emu, uno, name):
    r = estop_under_flood(emu, uno, FLOODS[name])
    print(f"{name}: last pulse change {r['last_change_ms']:.1f} ms after the ! byte")
    st = r["status"]
    assert st is not None and st.state == "Stop", st
    assert 5 < st.angles[3] < 80  # stopped on the way, not at the end of the move
    assert r["last_change_ms"] <= ESTOP_BOUND_MS, r["after"]
    emu.wait_pulses(expected(st.angles), tol=10)  # holding where it stopped


# ------------------------------------------------------------------ 2: power-up race

BOOT_US = 5000  # the firmware is listening well before this after a reset
PHASES = 400  # one every 50 us: a whole 20 ms frame
HOLD = [30, -20, 10, 45, -30, 70]  # every channel away from the limp (home) pose


def first_pulses_after_power_up(emu: Emulator, phases: int = PHASES) -> list[tuple]:
    """Resets the AVR ``phases`` times and sends ``P`` at an arrival phase swept across one
    frame; returns every (phase_us, pin, width, wanted) whose first pulse was wrong."""
    want = expected(HOLD)
    line = framed(body("P", HOLD))
    wrong = []
    emu.control("PACE 0")  # nothing talks to the host here: run as fast as simavr goes
    try:
        for k in range(phases):
            emu.hw_reset("reset-pin")
            with emu._cond:
                start = len(emu.pulse_log)
            delay = BOOT_US + k * FRAME_MS * 1000 // phases
            emu.send_at(delay, line)

            def firsts(start=start):
                got: dict[int, float] = {}
                for pin, us, _ in emu.pulse_log[start:]:
                    got.setdefault(pin, us)
                return got if len(got) == len(PINS) else None

            got = emu.wait(firsts, 10, f"the first pulses of P at {delay} us")
            wrong += [(delay, p, got[p], want[p]) for p in PINS if abs(got[p] - want[p]) > 10]
    finally:
        emu.control("PACE 1")
    return wrong


def test_first_pulse_after_power_up_has_the_new_width_at_every_phase(emu):
    wrong = first_pulses_after_power_up(emu)
    print(f"{len(wrong)} wrong first pulses in {PHASES} power-ups")
    assert wrong == []


# ------------------------------------------------------------------ 3: speed limit


def frame_limit_us(ch: int, frames_: int) -> float:
    c = CHANNELS[ch]
    return c.max_speed_dps * abs(c.servo.us_per_deg) * FRAME_MS / 1000 * frames_ + 1.0


def worst_frame_change(emu: Emulator, since_ms: float) -> tuple[float, list]:
    """Over the pulses recorded after ``since_ms``: the largest change between consecutive
    recorded pulses of a pin relative to its speed limit over the frames between them, and the
    changes over the limit."""
    with emu._cond:
        log = list(emu.pulse_log)
    worst, over = 0.0, []
    for ch, pin in enumerate(PINS):
        mine = [e for e in log if e[0] == pin]
        for prev, cur in itertools.pairwise(mine):
            if pulse_start_ms(cur) <= since_ms:
                continue
            n = max(1, round((pulse_start_ms(cur) - pulse_start_ms(prev)) / FRAME_MS))
            ratio = abs(cur[1] - prev[1]) / frame_limit_us(ch, n)
            worst = max(worst, ratio)
            if ratio > 1:
                over.append((ch + 1, prev[1], cur[1], n))
    return worst, over


def speed_limit_figures(emu: Emulator, port: ArmPort) -> dict:
    """P while powered, then $T on two channels: the worst per-frame change relative to the
    speed limit for each (<= 1: within it), and the biggest one-frame jump in us."""
    out = {}
    assert port.reply(body("P", POWER_UP)) == "ok"
    emu.wait_pulses(expected(POWER_UP))
    frames(port, 2)
    pose = [70, -40, 60, 90, -80, 90]
    t = emu.sim_ms
    assert port.reply(body("P", pose)) == "ok"
    emu.wait_pulses(expected(pose), tol=5, timeout=30)  # 3 s of simulated motion
    out["P"] = worst_frame_change(emu, t)
    frames(port, 2)
    trims = (200, 0, 0, 0, 0, -200)
    t = emu.sim_ms
    assert port.reply("$T 1 200") == "ok"
    # one at a time: a trim still easing is motion, and the next one waits for it (error:12)
    emu.wait_pulses(expected(pose, (200, 0, 0, 0, 0, 0)), tol=3, timeout=30)
    frames(port, 2)  # the last microseconds (the bridge measures within ~2 us)
    assert port.reply("$T 6 -200") == "ok"
    emu.wait_pulses(expected(pose, trims), tol=5, timeout=30)
    out["$T"] = worst_frame_change(emu, t)
    return out


def test_p_while_powered_and_trims_stay_within_the_speed_limit(emu, uno):
    figures = speed_limit_figures(emu, uno)
    for what, (worst, over) in figures.items():
        print(f"{what}: worst frame change {worst:.2f} of the speed limit")
        assert over == [], (what, over)
    # P moves at the sticky speed (30 deg/s: a third of the slowest VMAX), a trim at the limit
    assert figures["P"][0] > 0.2
    assert figures["$T"][0] > 0.5
    st = uno.status()
    assert st.state == "Idle" and st.angles == [70, -40, 60, 90, -80, 90]


# ------------------------------------------------------------------ 4: reset cause


def banner_cause(port: ArmPort, timeout: float = 10) -> str:
    """The RST: word of the next banner on the port."""
    while True:
        line = port.readline(timeout)
        if "[ARMPENDANT" in line:  # a reset may cut the line before it short
            body_ = check_report(line[line.index("[ARMPENDANT") :])
            assert BANNER.fullmatch(body_), body_
            return body_.rsplit("RST:", 1)[1].rstrip("]")


def first_banner_cause(emu, port: ArmPort) -> str:
    """The cause in the first banner after the port opened. pyserial flushes its input right
    after open: on a loaded machine the boot banner can land before that flush and be lost (CI
    saw it once), so until a banner comes, Ctrl-X asks for it again; both say the same cause."""
    emu.wait(lambda: emu.resets >= 1, 10, "the DTR reset on open")
    for _ in range(20):
        try:
            return banner_cause(port, timeout=0.5)
        except TimeoutError:
            port.write(b"\x18")
    raise AssertionError("no banner after the port opened, even on Ctrl-X")


def test_the_banner_says_why_the_board_started(emu):
    with contextlib.closing(ArmPort(emu.path)) as port:
        assert first_banner_cause(emu, port) == "reset-pin"  # opening the port is the DTR reset
        port.sync()
        for cause in ("brown-out", "power-on", "watchdog", "reset-pin"):
            emu.hw_reset(cause)
            assert banner_cause(port) == cause
            port.write(b"\x18")  # the Ctrl-X banner repeats why the board started
            assert banner_cause(port) == cause
            assert port.status().state == "Limp"
