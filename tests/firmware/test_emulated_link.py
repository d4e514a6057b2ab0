"""The pendant's link driver (app.link.ArmLink) driving the real firmware in simavr."""

from __future__ import annotations

import asyncio
import contextlib

import pytest

from app.link import ArmLink, CommandRefused
from tests.support.aio import run, until
from tests.support.emulator import BUILD, make, running, servos

pytestmark = pytest.mark.firmware

SERVOS = servos()


def expected(angles) -> dict[int, float]:
    return {s.pin: s.pulse_us(q) for s, q in zip(SERVOS, angles, strict=True)}


@contextlib.asynccontextmanager
async def connected(emu, baud: int = 115200):
    """An ArmLink on the emulator's pty, connected; link events are kept for failure messages."""
    link = ArmLink(emu.path, baud)
    events = []
    link.add_listener(lambda ev: events.append(ev) if not hasattr(ev, "angles") else None)
    await link.start()
    try:
        await link.wait_connected(10)
        yield link
    except BaseException as exc:
        exc.add_note(
            f"link events: {events}; last error: {link.last_error}; "
            f"bridge saw {emu.resets} opens, {emu.closes} closes"
        )
        raise
    finally:
        await link.close()


def test_link_connects_and_reads_the_firmware_info(emu):
    async def go():
        async with connected(emu) as link:
            assert link.info.firmware == "armpendant-uno"
            assert link.info.rx_window == 63
            assert [c.max_deg for c in link.info.channels] == [90, 60, 90, 120, 90, 90]
            assert link.status is not None and link.status.state == "Limp"
            assert emu.resets >= 1

    run(go())


def test_link_moves_the_servos_and_status_agrees(emu):
    async def go():
        async with connected(emu) as link:
            await link.power_up([0, 0, 0, 0, 0, 45])
            await link.move([30, -20, 10, 45, -30], gripper=70, speed=90)
            st = await until(
                lambda: link.status.state == "Idle" and link.status.angles[0] == 30 and link.status,
                10,
                "the move to finish",
            )
            assert list(st.angles) == [30, -20, 10, 45, -30, 70]
            await asyncio.to_thread(emu.wait_pulses, expected(st.angles), 10.0, 8.0)

    run(go())


def test_link_sees_refusals_and_the_arm_stays_put(emu):
    async def go():
        async with connected(emu) as link:
            await link.power_up([0, 0, 0, 0, 0, 45])
            with pytest.raises(CommandRefused) as exc:
                await link.move([0, 0, 0, 0, 95])
            assert exc.value.code == 4 and exc.value.detail == "ch5"
            with pytest.raises(CommandRefused) as exc:
                await link.command("$D 50")
            assert exc.value.code == 10
            await asyncio.to_thread(emu.wait_pulses, expected([0, 0, 0, 0, 0, 45]), 10.0, 8.0)
            assert link.status.targets == (0, 0, 0, 0, 0, 45)

    run(go())


def test_link_jog_stream_then_deadman(emu):
    async def go():
        async with connected(emu) as link:
            await link.power_up([0, 0, 0, 0, 0, 45])
            await link.set_speed(60)
            for q in range(1, 16):  # a 50 Hz stream, as the pendant sends it
                await link.jog([float(q), 0, 0, 0, 0])
                await asyncio.sleep(0.02)
            await until(lambda: link.status.state == "Jog", 5, "Jog")
            st = await until(
                lambda: link.status.state == "Idle" and link.status, 5, "the deadman halt"
            )
            assert 0 < st.angles[0] <= 15 and st.targets == st.angles

    run(go())


def test_link_estop_latches_in_the_firmware(emu):
    async def go():
        async with connected(emu) as link:
            await link.power_up([0, 0, 0, 0, 0, 45])
            await link.move([60, 0, 0, 0, 0], speed=20)
            await until(lambda: link.status.angles[0] >= 4, 5, "motion")
            link.estop()
            st = await until(lambda: link.status.state == "Stop" and link.status, 5, "Stop")
            with pytest.raises(CommandRefused) as exc:
                await link.move([0, 0, 0, 0, 0])
            assert exc.value.code == 7
            await asyncio.to_thread(emu.wait_pulses, expected(st.angles), 10.0, 8.0)
            await link.clear()
            await until(lambda: link.status.state == "Idle", 5, "Idle after $X")

    run(go())


def test_link_at_9600_baud_like_an_hc05(emulation_build):
    """The BAUD=9600 build (an HC-05 at its factory rate) with the driver at 9600."""
    make("all", "BUILD=build/b9600", "BAUD=9600")
    _, bridge = emulation_build

    async def go(emu):
        async with connected(emu, baud=9600) as link:
            await link.power_up([0, 0, 0, 0, 0, 45])
            await link.move([-30, 20, 0, 0, 0], speed=90)
            st = await until(
                lambda: (s := link.status).state == "Idle" and s.angles[0] == -30 and s, 10, "move"
            )
            await asyncio.to_thread(emu.wait_pulses, expected(st.angles), 10.0, 8.0)

    with running(BUILD / "b9600" / "armpendant.elf", bridge) as emu:
        run(go(emu))
