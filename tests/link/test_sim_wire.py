"""The simulated arm spoken to byte by byte through a real pty (pyserial, no driver)."""

from __future__ import annotations

import time

import pytest

from app.link.crc import with_crc
from app.link.pty_sim import start_pty_sim
from tests.link.conftest import Wire, wait_for

POWER = "P 0 0 0 0 0 45"


def test_banner_and_info_are_exact(wire: Wire) -> None:
    assert wire.reset() == with_crc("[ARMPENDANT 1 firmware 0.1.0|RST:power-on]")
    wire.send(b"$I\n")
    lines, reply = wire.reply()
    assert reply == "ok"
    assert lines[0] == with_crc("[INFO|FW:armpendant-sim|V:0.1.0|P:1|CH:6|RX:63|DM:500|EE:0]")
    assert lines[1] == with_crc("[CH:1|MIN:-90|MAX:90|VMAX:90|HOME:0]")
    assert lines[6] == with_crc("[CH:6|MIN:0|MAX:90|VMAX:180|HOME:45]")
    assert len(lines) == 7


@pytest.mark.parametrize(
    ("line", "crc", "reply"),
    [
        ("Q 1", True, "error:1"),
        ("m 0 0 0 0 0", True, "error:1"),
        ("M 0 0 0 0 1.25", True, "error:2"),
        ("M 0 0 0 0 x", True, "error:2"),
        ("M 0 0 0 0 0 F30 1", True, "error:2"),
        ("M 0 0 0 0 0", False, "error:3"),
        ("$X", False, "error:3"),
        ("M 0 0 0 0 91", True, "error:4 ch5"),
        ("G 95", True, "error:4 ch6"),
        ("M 0 0 0 0", True, "error:5"),
        ("J 0 0 0 0 0 0", True, "error:5"),
        ("H 1", True, "error:5"),
        ("M 0 0 0 0 0 F0.5", True, "error:9"),
        ("F 181", True, "error:9"),
        ("G 10 F181", True, "error:9"),
        ("$D 99", True, "error:10"),
        ("$R 10", True, "error:10"),
        ("$T 7 0", True, "error:10"),
        ("$T 1 201", True, "error:10"),
        ("$L 1 -100 0", True, "error:10"),
        ("$D 100.5", True, "error:2"),
        ("$D 300.0", True, "ok"),
        ("H", False, "ok"),
        ("", False, "ok"),
        ("M 1 2 3 4 5 6 F90", True, "ok"),
        ("  J  1 2   3 4 5 ", True, "ok"),
    ],
)
def test_replies(wire: Wire, line: str, crc: bool, reply: str) -> None:
    assert wire.request(POWER) == "ok"
    assert wire.request(line, crc=crc) == reply


def test_wrong_checksum_refused_even_where_optional(wire: Wire) -> None:
    good = with_crc("$I")
    bad = good[:-1] + ("0" if good[-1] != "0" else "1")
    wire.send(f"{bad}\n".encode())
    assert wire.reply() == ([], "error:3")
    wire.send(f"{good.lower()}\n".encode())
    assert wire.reply()[1] == "error:3"


def test_limp_until_power_up_and_estop_latch(wire: Wire, pty_sim) -> None:
    assert wire.request("M 10 0 0 0 0") == "error:8"
    assert wire.request(POWER) == "ok"
    assert wire.request("J 10 0 0 0 0") == "ok"
    wire.send(b"!")
    wait_for(lambda: pty_sim.arm.state == "Stop", what="stop")
    assert pty_sim.arm.targets == pty_sim.arm.current
    for line in ("M 0 0 0 0 0", "J 0 0 0 0 0", "G 10", POWER):
        assert wire.request(line) == "error:7"
    assert wire.request("H") == "ok"
    assert pty_sim.arm.state == "Stop"
    assert wire.request("$X") == "ok"
    assert pty_sim.arm.state == "Idle"
    assert wire.request("M 0 0 0 0 0") == "ok"


def test_too_long_line_is_refused_whole(wire: Wire, pty_sim) -> None:
    assert wire.request(POWER) == "ok"
    long = "M 1 2 3 4 5" + " " * 40
    assert wire.request(long) == "error:6"
    assert pty_sim.arm.targets[:5] == [0, 0, 0, 0, 0]
    assert wire.request("M 1 2 3 4 5") == "ok"  # the next line is read normally


def test_crlf_and_realtime_mid_line(wire: Wire, pty_sim) -> None:
    assert wire.request(POWER) == "ok"
    line = (with_crc("M 5 0 0 0 0") + "\r\n").encode()
    wire.send(line[:4] + b"?" + line[4:])
    first = wire.readline()
    assert first.startswith("<Idle|A:0,0,0,0,0,45|"), first
    assert wire.readline() == "ok"
    assert pty_sim.arm.targets[0] == 5


def test_ctrl_x_discards_partial_line_and_halts(wire: Wire, pty_sim) -> None:
    assert wire.request(POWER) == "ok"
    assert wire.request("M 40 0 0 0 0 F10") == "ok"
    wait_for(lambda: pty_sim.arm.current[0] > 0, what="moving")
    wire.send(with_crc("M 30 0 0 0 0").encode())  # no newline yet
    assert wire.reset().startswith("[ARMPENDANT")
    wire.send(b"\n")  # ends the (discarded) partial line: an empty line, answered ok
    assert wire.reply()[1] == "ok"
    arm = pty_sim.arm
    assert arm.state == "Idle" and arm.targets == arm.current and arm.targets[0] < 30


def test_move_synchronised_at_speed_and_clamped(wire: Wire, pty_sim) -> None:
    arm = pty_sim.arm
    assert wire.request(POWER) == "ok"
    assert wire.request("M 45 20 0 0 0 F180") == "ok"  # joint 1 is clamped to 90 deg/s
    # the arm's own plan, not the test's clock: 45 deg at 90 deg/s = 0.5 s, so joint 2 runs
    # its 20 deg at 40 deg/s
    assert arm.speeds[:2] == pytest.approx([90, 40])
    wait_for(lambda: arm.current[1] >= 10, what="half way")
    cur = list(arm.current)
    assert abs(cur[0] / 45 - cur[1] / 20) < 0.1  # both channels at the same fraction
    wait_for(lambda: arm.state == "Idle", what="arrived")
    assert arm.current[:2] == [45, 20]


def test_deadman_and_periodic_reports(wire: Wire, pty_sim) -> None:
    assert wire.request(POWER) == "ok"
    assert wire.request("$D 200") == "ok"
    assert wire.request("$R 50") == "ok"
    assert wire.request("J 90 0 0 0 0") == "ok"
    states, seqs = [], []
    while "Idle" not in states or len(states) < states.index("Idle") + 3:  # 2 more after it
        line = wire.readline(timeout=10)
        if line.startswith("<"):
            states.append(line[1:].split("|")[0])
            seqs.append(int(line.split("|N:")[1].split(">")[0]))
    jogging = states.index("Idle")
    assert set(states[:jogging]) == {"Jog"} and set(states[jogging:]) == {"Idle"}, states
    assert pty_sim.arm.current[0] < 30  # the deadman stopped it long before 90
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    # a 200 ms deadman over 50 ms reports, both by the arm's clock: a busy machine may skip
    # reports, never add any
    assert 1 <= jogging <= 6, states


def test_overrun_is_counted_without_flow_control(wire: Wire, pty_sim) -> None:
    pty_sim.arm.stall(0.5)  # main loop busy: the ring can only fill
    burst = (with_crc("H") + "\n").encode() * 20  # 100 bytes into a 63-byte ring
    wire.send(burst)
    wait_for(lambda: pty_sim.arm.stats.overruns == len(burst) - 63, what="37 bytes overrun")
    assert pty_sim.arm.rx_free() == 0


def test_wire_is_paced_at_the_baud_rate() -> None:
    with start_pty_sim(9600) as sim:
        w = Wire(sim.path, 9600)
        w.reset()
        body = with_crc("F 30")
        t0 = time.monotonic()
        for _ in range(10):
            w.send(f"{body}\n".encode())
        for _ in range(10):
            assert w.reply()[1] == "ok"
        elapsed = time.monotonic() - t0
        w.close()
    wire_time = 10 * (len(body) + 1 + 3) * 10 / 9600  # lines in, oks out (overlapping)
    assert elapsed >= 10 * (len(body) + 1) * 10 / 9600
    assert elapsed < wire_time + 2.0  # generous: the machine may be busy


def test_random_commands_round_trip_over_the_pty() -> None:
    """Hypothesis-generated moves, jogs and gripper commands, sent as bytes through the pty,
    land exactly; a byte corrupted on the way is refused and changes nothing."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from app.link import protocol as p

    with start_pty_sim(115200) as sim:
        w = Wire(sim.path)
        w.reset()
        assert w.request(POWER) == "ok"
        arm = sim.arm
        lims = [c for c in arm.channels]
        q5 = st.tuples(
            *(st.integers(int(c.min_deg * 10), int(c.max_deg * 10)) for c in lims[:5])
        ).map(lambda t: [v / 10 for v in t])
        grip = st.integers(0, 900).map(lambda v: v / 10)

        @settings(max_examples=60, deadline=None)
        @given(q5, grip, st.sampled_from("MJG"), st.integers(0, 40), st.booleans())
        def check(q, g, kind, where, corrupt) -> None:
            body = {"M": p.move_body(q, g), "J": p.jog_body(q), "G": p.gripper_body(g)}[kind]
            wire = bytearray(p.line(body))
            before = list(arm.targets)
            if corrupt:
                i = where % (len(wire) - 1)
                wire[i] = wire[i] ^ 0x04 if wire[i] ^ 0x04 not in b"\n!?\x18" else ord("#")
            w.send(bytes(wire))
            reply = w.reply()[1]
            if corrupt:
                assert reply.startswith("error:"), (bytes(wire), reply)
                assert arm.targets == before
                return
            assert reply == "ok"
            if kind in "MJ":
                assert arm.targets[:5] == q
            if kind in "MG":
                assert arm.targets[5] == g
            assert w.request("H") == "ok"  # the deadman never needs to end a jog here

        check()
        w.close()


def test_eeprom_settings_tighten_limits_and_trim_pulses(wire: Wire, pty_sim) -> None:
    arm = pty_sim.arm
    assert arm.pulses_us() == [0] * 6  # limp: no pulses
    assert wire.request(POWER) == "ok"
    assert arm.pulses_us()[:3] == [1500, 1500, round(1500 - 15 * 11.111)]
    assert wire.request("$L 1 -10 10") == "ok"
    assert wire.request("$T 1 25") == "ok"
    assert wire.request("M 20 0 0 0 0") == "error:4 ch1"
    assert wire.request("M 10 0 0 0 0") == "ok"
    wire.send(b"$S\n")
    lines, reply = wire.reply()
    assert reply == "ok"
    assert lines[0] == with_crc("[SET|DM:500|RP:0|F:30|EE:1]")
    assert lines[1] == with_crc("[SET|CH:1|MIN:-10|MAX:10|TRIM:25]")
    wait_for(lambda: arm.current[0] == 10, what="move")
    # the trim's easing paused for the move (a trim never adds to a motion): it ends at rest
    want = round(1500 + 10 * 11.111 + 25)
    wait_for(lambda: arm.pulses_us()[0] == want, what="the trim eased in at rest")
    assert wire.request("$E") == "ok"
    assert wire.request("M 20 0 0 0 0") == "ok"
    assert arm.trims == [0] * 6
