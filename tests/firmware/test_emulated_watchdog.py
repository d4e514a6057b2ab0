"""The AVR watchdog in the real firmware under simavr: a hung main loop resets the board within
the watchdog period, the board comes back Limp (no servo pulses until the host sends ``P``),
and the link driver re-handshakes without replaying motion.

The hang is the ``$W`` command of the ``make TEST_HOOKS=1`` build (firmware/build-test/): it
answers ``ok`` and then spins with interrupts on, never feeding the watchdog. The first tests
check that the shipped build has no such command.

The port stays open through the hang (the raw test keeps its ArmPort, the link test holds a
second descriptor on the pty, as an HC-05 link that a reconnect does not reset): the bridge
resets the AVR only when the port is first opened (DTR), so nothing but the watchdog can end
the hang. The reset shows on the bridge's side channel as a ``WDRESET`` line (the bridge's
reset hook tells a reset the AVR did itself from one it did on a port open) and on the pty as
the boot banner.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import subprocess
import time

import pytest

from app.link import ArmLink, LinkDown, LinkEvent
from tests.conftest import require_tool
from tests.support.aio import run, until
from tests.support.emulator import expected, frames
from tests.support.wire import BANNER, ArmPort, check_report, framed

pytestmark = pytest.mark.firmware

WDT_ON = 0x0E  # WDE | WDP2 | WDP1: system reset after 1 s
WDT_PERIOD_MS = 1024  # WDTO_1S: 2**17 cycles of the 128 kHz watchdog oscillator
CATCH_UP_MS = 200  # the most simulated time the bridge runs fast to catch up with the wall
MARGIN_MS = 500  # the host's reaction time between the last bridge line and sending $W
POWER_UP = [0, 0, 0, 0, 0, 45]
# Every channel differs from the home pose a limp firmware reports (and would pulse at, if it
# pulsed): the bridge prints a pulse width only when it changes, so a pulse after the reset
# could not hide behind the width printed before it.
HOLD = [30, -20, 10, 45, -30, 70]
AFTER = [-20, 15, 40, 60, 20, 20]


def body(cmd: str, pose) -> str:
    return cmd + " " + " ".join(map(str, pose))


def watchdog_reset_ms(emu, since_ms: int, timeout: float = 5.0) -> int:
    """Simulated ms of the first reset the AVR did by itself after ``since_ms``; the firmware
    then switches the watchdog off first thing (WDTCSR 0) before setup() re-arms it."""
    reset_ms = emu.wait(
        lambda: next((ms for ms in emu.self_resets if ms > since_ms), None),
        timeout,
        "the watchdog reset",
    )
    emu.wait(
        lambda: any(v == 0 and ms >= reset_ms for v, ms in emu.wdt_log),
        5,
        "the firmware switching the watchdog off after the reset",
    )
    return reset_ms


def check_reset_period(emu, before_ms: int, reset_ms: int, wall_s: float) -> None:
    # before_ms (the bridge's latest line before $W was sent) precedes the last wdt_reset(),
    # so the reset can come no sooner than one period after it; the margin is the host's delay
    # between that line and $W. Simulated time never runs ahead of the wall clock, but a bridge
    # that fell behind on a busy host catches up by up to CATCH_UP_MS before it gives the lag
    # up (firmware/sim/bridge.c), so at least one period less that passes in wall time between
    # sending $W and seeing the reset (measured: 0.95 s on a busy host, old firmware too).
    sim = reset_ms - before_ms
    print(f"watchdog reset {sim} sim ms after the hang began, {wall_s:.3f} s wall")
    assert WDT_PERIOD_MS - 2 <= sim <= WDT_PERIOD_MS + MARGIN_MS, sim
    assert wall_s >= (WDT_PERIOD_MS - CATCH_UP_MS - 20) / 1000, wall_s
    emu.wait(lambda: emu.wdtcsr == WDT_ON, 5, "the watchdog re-armed by setup()")


def check_no_pulse_since(emu, reset_ms: int) -> None:
    """No servo pulse began after the reset. A pulse the reset cut short ends, for the bridge,
    only when setup() drives its pin low (a fraction of a ms later), but it began before; the
    bridge prints whole ms, hence the 1 ms of slack."""
    late = [p for p in emu.pulse_log if p[2] - p[1] / 1000 > reset_ms + 1]
    assert late == [], f"pulses after the watchdog reset at {reset_ms} ms: {late}"


def symbols(elf) -> str:
    require_tool("avr-nm")
    r = subprocess.run(["avr-nm", "-C", str(elf)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_the_shipped_firmware_refuses_the_hang_command(uno):
    assert uno.reply("$W") == "error:1"
    assert uno.reply("$W", crc=False) == "error:1"  # unknown word comes before no checksum
    assert uno.reply("H", crc=False) == "ok"  # still answering: nothing hung


def test_only_the_test_build_carries_the_hang_hook(emulation_build, hooked_build):
    assert "arm_test_hang" in symbols(hooked_build[0])
    assert "arm_test_hang" not in symbols(emulation_build[0])


def test_a_hung_loop_is_reset_by_the_watchdog_and_comes_back_limp(hooked_emu):
    emu = hooked_emu
    with contextlib.closing(ArmPort(emu.path)) as port:
        port.sync()
        boot = port.status()
        assert boot.state == "Limp"
        assert port.reply(body("P", POWER_UP)) == "ok"
        assert port.reply(body("M", HOLD) + " F180") == "ok"
        port.wait_status(lambda s: s.state == "Idle", 8, "the move")
        emu.wait_pulses(expected(HOLD))
        resets, before_ms = emu.resets, emu.sim_ms

        t_sent = time.monotonic()
        assert port.reply("$W") == "ok"
        port.write(framed(body("M", AFTER)))  # reaches the hung board: must never run
        after_hang = []
        while not BANNER.fullmatch(banner := check_report(line := port.readline(10))):
            after_hang.append(line)
        wall = time.monotonic() - t_sent
        assert after_hang == []  # the hung board answered nothing
        assert banner.endswith("|RST:watchdog]")  # and it says why it started again

        reset_ms = watchdog_reset_ms(emu, before_ms)
        assert emu.resets == resets  # the watchdog reset it, not a port open
        check_reset_period(emu, before_ms, reset_ms, wall)

        st = port.status()
        assert (st.state, st.angles, st.targets) == ("Limp", boot.angles, boot.targets)
        frames(port)  # 100 ms of servo frames; the lost M is never answered either
        check_no_pulse_since(emu, reset_ms)
        assert port.reply(body("M", AFTER)) == "error:8"  # the host must power it up first
        assert port.reply(body("P", AFTER)) == "ok"
        emu.wait_pulses(expected(AFTER))


def test_the_link_rehandshakes_after_a_watchdog_reset_and_never_replays_motion(hooked_emu):
    emu = hooked_emu

    async def go(link: ArmLink, events: list) -> None:
        await link.start()
        await link.wait_connected(10)
        boot = link.status
        assert boot.state == "Limp"
        await link.power_up(POWER_UP)
        await link.move(HOLD[:5], gripper=HOLD[5], speed=90)
        await until(
            lambda: link.status.state == "Idle" and list(link.status.angles) == HOLD, 10, "HOLD"
        )
        await asyncio.to_thread(emu.wait_pulses, expected(HOLD))
        resets, before_ms, sent = emu.resets, emu.sim_ms, link.stats.lines_sent

        t_sent = time.monotonic()
        assert await link.command("$W") == []
        with pytest.raises(LinkDown):  # in flight to the hung board: dropped, not retried
            await link.move(AFTER[:5], gripper=AFTER[5], speed=90)
        await until(lambda: link.stats.connects == 2 and link.state == "connected", 15, "relink")
        wall = time.monotonic() - t_sent
        reset_ms = await asyncio.to_thread(watchdog_reset_ms, emu, before_ms)
        assert emu.resets == resets
        check_reset_period(emu, before_ms, reset_ms, wall)

        lost = [e.message for e in events if e.kind == "lost"]
        assert len(lost) == 1 and link.stats.losses == 1, lost
        assert [e.message for e in events if e.kind == "restarted"] == ["watchdog"]
        assert link.take_restart() == "watchdog"  # lost first for no status: then seen Limp
        assert [e.kind for e in events if e.kind == "dropped"] == ["dropped"]
        assert link.stats.dropped_commands == 1
        assert link.stats.lines_sent - sent == 4  # $W, the M, then only $I and $R
        assert link.status.state == "Limp" and link.status.targets == boot.targets
        seq = link.status.seq
        await until(lambda: link.status.seq >= seq + 3, 5, "three more status reports")
        assert link.status.state == "Limp" and link.stats.refused == 0
        assert link.stats.lines_sent - sent == 4
        check_no_pulse_since(emu, reset_ms)
        print(f"link lost ({lost[0]}) and connected again {wall:.3f} s after the hang began")

        await link.power_up(AFTER)
        await asyncio.to_thread(emu.wait_pulses, expected(AFTER))

    async def main() -> None:
        link = ArmLink(emu.path)
        events: list[LinkEvent] = []
        link.add_listener(lambda ev: events.append(ev) if isinstance(ev, LinkEvent) else None)
        try:
            await go(link, events)
        except BaseException as exc:
            exc.add_note(f"link events: {events}; stats: {link.stats}")
            raise
        finally:
            await link.close()

    # a second descriptor holds the port open, so the driver's reconnect does not reset the AVR
    keeper = os.open(emu.path, os.O_RDWR | os.O_NOCTTY)
    try:
        emu.wait(lambda: emu.resets == 1, 5, "the reset on the first open")
        run(main())
    finally:
        os.close(keeper)
