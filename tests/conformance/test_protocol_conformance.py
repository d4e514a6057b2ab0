"""docs/protocol.md as raw serial transactions, run against both implementations."""

from __future__ import annotations

import pytest

from tests.support.wire import BANNER, check_report, crc8, framed

pytestmark = pytest.mark.firmware

INFO_CHANNELS = [
    "[CH:1|MIN:-90|MAX:90|VMAX:90|HOME:0]",
    "[CH:2|MIN:-60|MAX:60|VMAX:90|HOME:0]",
    "[CH:3|MIN:-60|MAX:90|VMAX:90|HOME:0]",
    "[CH:4|MIN:-60|MAX:120|VMAX:120|HOME:0]",
    "[CH:5|MIN:-90|MAX:90|VMAX:120|HOME:0]",
    "[CH:6|MIN:0|MAX:90|VMAX:180|HOME:45]",
]


def test_ctrl_x_prints_the_banner(arm):
    arm.write(b"\x18")
    line = arm.readline()
    assert BANNER.fullmatch(check_report(line))


def test_info_handshake(arm):
    lines = arm.send("$I", crc=False)
    assert lines[-1] == "ok"
    head = check_report(lines[0])
    fields = dict(f.split(":", 1) for f in head.strip("[]").split("|")[1:])
    assert fields["FW"] == {"sim": "armpendant-sim", "firmware": "armpendant-uno"}[arm.kind]
    assert (fields["P"], fields["CH"], fields["RX"], fields["DM"], fields["EE"]) == (
        "1", "6", "63", "500", "0",
    )  # fmt: skip
    assert [check_report(x) for x in lines[1:-1]] == INFO_CHANNELS
    assert arm.send("$I") == lines  # with a checksum too


def test_boot_state_is_limp_and_motion_needs_power(arm):
    st = arm.status()
    assert st.state == "Limp"
    assert st.angles == [0, 0, 0, 0, 0, 45]
    assert arm.reply("M 0 0 0 0 0") == "error:8"
    assert arm.reply("J 0 0 0 0 0") == "error:8"
    assert arm.reply("G 10") == "error:8"
    assert arm.reply("F 20") == "ok"


def test_power_up_sets_current_and_target(arm):
    assert arm.reply("P 10 -20.5 30 40 -50 60") == "ok"
    st = arm.status()
    assert (st.state, st.angles, st.targets) == (
        "Idle", [10, -20.5, 30, 40, -50, 60], [10, -20.5, 30, 40, -50, 60],
    )  # fmt: skip


def test_status_sequence_counts_up(arm):
    seqs = [arm.status().seq for _ in range(4)]
    assert seqs == list(range(seqs[0], seqs[0] + 4))


def test_move_arrives_and_returns_to_idle(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M 20 -10 5 0 0 60 F90") == "ok"
    assert arm.status().state == "Move"
    st = arm.wait_status(lambda s: s.state == "Idle", 5, "the move to finish")
    assert st.angles == [20, -10, 5, 0, 0, 60]


def test_checksums(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M 10 0 0 0 0", crc=False) == "error:3"  # missing where required
    assert arm.reply("$X", crc=False) == "error:3"
    lettered = next(  # a move whose checksum has a hex letter, sent in lower case
        b for b in (f"M {q} 0 0 0 0" for q in range(10, 40)) if not framed(b)[-3:-1].isdigit()
    )
    line = framed(lettered).decode()
    arm.write((line[:-3] + line[-3:].lower()).encode())
    assert arm.replies() == ["error:3"]
    good = framed("M 10 0 0 0 0").decode().strip()
    arm.write(b"H*00\n")  # wrong checksum on a command that needs none
    assert arm.replies() == ["error:3"]
    bad = good[:2] + ("2" if good[2] != "2" else "3") + good[3:]
    arm.write((bad + "\n").encode())
    assert arm.replies() == ["error:3"]
    assert arm.status().targets[0] == 0


def test_single_byte_corruptions_never_move(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    good = framed("M 10 -20 30 40 50").decode().strip()
    for i in range(len(good)):
        for ch in "0A -.*M":
            if ch == good[i]:
                continue
            bad = good[:i] + ch + good[i + 1 :]
            arm.write((bad + "\n").encode())
            reply = arm.replies()
            assert reply[-1].startswith("error:"), (bad, reply)
    st = arm.status()
    assert st.targets == [0, 0, 0, 0, 0, 45] and st.state == "Idle"


@pytest.mark.parametrize(
    ("body", "reply"),
    [
        ("Q 1", "error:1"),
        ("$Z", "error:1"),
        ("M 1.25 0 0 0 0", "error:2"),
        ("M 1 0 0 x 0", "error:2"),
        ("M 1 F20 0 0 0 0", "error:2"),
        ("J 1 0 0 0 0 F20", "error:2"),
        ("$D 100.5", "error:2"),
        ("M 0 0 0 0", "error:5"),
        ("M 0 0 0 0 0 0 0", "error:5"),
        ("P 0 0 0 0 0", "error:5"),
        ("G 1 2", "error:5"),
        ("M 10 10 10 10 91", "error:4 ch5"),
        ("M 0 0 0 0 0 90.1", "error:4 ch6"),
        ("J -91 0 0 0 0", "error:4 ch1"),
        ("G -0.1", "error:4 ch6"),
        ("P 0 61 0 0 0 0", "error:4 ch2"),
        ("F 0.9", "error:9"),
        ("F 180.1", "error:9"),
        ("M 1 0 0 0 0 F0", "error:9"),
        ("G 10 F181", "error:9"),
        ("$D 99", "error:10"),
        ("$R 19", "error:10"),
        ("$T 1 201", "error:10"),
        ("$T 7 0", "error:10"),
        ("$L 1 -91 90", "error:10"),
        ("$L 1 10 5", "error:10"),
    ],
)
def test_refusals_change_nothing(arm, body, reply):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply(body) == reply
    st = arm.status()
    assert (st.state, st.targets) == ("Idle", [0, 0, 0, 0, 0, 45])


def test_limits_are_inclusive(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M -90 -60 -60 -60 -90 0 F180") == "ok"
    assert arm.reply("M 90 60 90 120 90 90 F180") == "ok"


def test_line_length_limit(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    body = "M 1 1 1 1 1"
    while len(framed(body)) < 48:
        body = body.replace("M ", "M  ", 1)
    assert len(framed(body)) == 48
    arm.write(framed(body))
    assert arm.replies() == ["ok"]
    arm.write(framed(body.replace("M ", "M  ", 1)))
    assert arm.replies() == ["error:6"]
    arm.write(b"A" * 120 + b"\n")
    assert arm.replies() == ["error:6"]
    assert arm.reply("H") == "ok"


def test_spaces_and_carriage_return(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    arm.write(framed("M  1   2 3 4 5")[:-1] + b"\r\n")
    assert arm.replies() == ["ok"]
    arm.write(b"\n")
    assert arm.replies() == ["ok"]


def test_estop_latches_until_clear(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M 60 0 0 0 0 F30") == "ok"
    arm.wait_status(lambda s: s.angles[0] >= 5, 5, "the move to start")
    arm.write(b"!")
    st = arm.wait_status(lambda s: s.state == "Stop", 3, "Stop")
    assert st.targets == st.angles and 5 <= st.angles[0] < 60
    for body in ("M 0 0 0 0 0", "J 0 0 0 0 0", "G 0", "P 0 0 0 0 0 45"):
        assert arm.reply(body) == "error:7"
    arm.write(b"\x18")  # reset keeps the latch
    assert BANNER.fullmatch(check_report(arm.readline()))
    assert arm.status().state == "Stop"
    assert arm.reply("$X") == "ok"
    assert arm.status().state == "Idle"
    assert arm.reply("M 0 0 0 0 0 F90") == "ok"


def test_estop_in_the_middle_of_a_line(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    line = framed("M 10 0 0 0 0")
    arm.write(line[:4])
    arm.write(b"!")
    arm.wait_status(lambda s: s.state == "Stop", 3, "Stop")
    arm.write(line[4:])
    assert arm.replies() == ["error:7"]


def test_ctrl_x_discards_a_partial_line_and_halts(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M 60 0 0 0 0 F30") == "ok"
    arm.wait_status(lambda s: s.angles[0] >= 3, 5, "the move to start")
    arm.write(b"M 1 2")
    arm.write(b"\x18")
    assert BANNER.fullmatch(check_report(arm.readline()))
    assert arm.reply("H") == "ok"  # the half line is gone, so H parses alone
    st = arm.status()
    assert st.state == "Idle" and st.targets == st.angles and st.angles[0] < 60


def test_halt_is_not_latched(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M 60 0 0 0 0 F30") == "ok"
    assert arm.reply("H") == "ok"
    st = arm.status()
    assert st.state == "Idle" and st.targets == st.angles
    assert arm.reply("M 0 0 0 0 0 F90") == "ok"


def test_deadman_stops_a_silent_jog(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("$D 300") == "ok"
    assert arm.reply("F 10") == "ok"
    assert arm.reply("J 90 0 0 0 0") == "ok"
    assert arm.status().state == "Jog"
    st = arm.wait_status(lambda s: s.state == "Idle", 5, "the deadman")
    assert st.targets == st.angles and 0 < st.angles[0] < 30
    assert arm.status().angles == st.angles  # and it stays put


def test_deadman_lets_a_gripper_move_finish(arm):
    """The gripper is not part of the jog stream: the deadman halts the joints only."""
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("$D 300") == "ok"
    assert arm.reply("F 10") == "ok"
    assert arm.reply("J 90 0 0 0 0") == "ok"
    assert arm.reply("G 80 F15") == "ok"
    st = arm.wait_status(lambda s: s.state != "Jog", 5, "the deadman")
    assert st.targets[0] == st.angles[0] < 30  # joint 1 halted
    assert st.targets[5] == 80  # the gripper keeps its target
    st = arm.wait_status(lambda s: s.state == "Idle", 10, "the gripper to arrive")
    assert st.angles[5] == 80 and st.angles[0] < 30


def test_jog_stream_keeps_moving(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("$D 5000") == "ok"  # a slow test host must not look like a silent stream
    assert arm.reply("F 90") == "ok"
    for q in range(2, 22, 2):
        assert arm.reply(f"J {q} 0 0 0 0") == "ok"
    st = arm.wait_status(lambda s: s.angles[0] == 20, 5, "the jog target")
    assert st.state == "Jog"


def test_automatic_reports(arm):
    assert arm.reply("$R 50") == "ok"
    seqs = []
    while len(seqs) < 4:
        line = arm.readline()
        if line.startswith("<"):
            seqs.append(int(check_report(line).rsplit("N:", 1)[1].rstrip(">")))
    assert seqs == list(range(seqs[0], seqs[0] + 4))
    assert arm.reply("$R 0") == "ok"


def test_flow_control_window(arm):
    """Lines sent back to back within the 63-byte window are all answered, in order."""
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    burst = framed("F 20") + framed("M 5 0 0 0 0") + framed("Q") + framed("G 50")
    assert len(burst) <= 63
    arm.write(burst)
    assert [arm.replies()[-1] for _ in range(4)] == ["ok", "ok", "error:1", "ok"]


def test_settings_trim_and_limits(arm):
    assert arm.reply("$T 2 -25") == "ok"
    assert arm.reply("$L 1 -45.5 45") == "ok"
    lines = arm.send("$S", crc=False)
    assert lines[-1] == "ok"
    bodies = [check_report(x) for x in lines[:-1]]
    assert bodies[0].startswith("[SET|DM:500|RP:0|F:")
    assert "[SET|CH:1|MIN:-45.5|MAX:45|TRIM:0]" in bodies
    assert "[SET|CH:2|MIN:-60|MAX:60|TRIM:-25]" in bodies
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("M 46 0 0 0 0") == "error:4 ch1"
    info = arm.send("$I")
    assert "[CH:1|MIN:-45.5|MAX:45|VMAX:90|HOME:0]" in [check_report(x) for x in info[1:-1]]
    assert check_report(info[0]).endswith("|EE:1]")
    assert arm.reply("$E") == "ok"
    assert arm.reply("M 90 0 0 0 0 F90") == "ok"


SERVO_SETTINGS = ("$T 2 -25", "$L 1 -45 45", "$E")


def test_servo_settings_are_refused_while_anything_moves_or_latched(arm):
    """Settings that move a servo are motion: error:12 while a move, a jog or the gripper
    runs, error:7 while latched; the speed and the other settings still answer; at rest ok."""
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    for start in ("M 60 0 0 0 0 F10", "J 10 0 0 0 0", "G 0 F10"):
        assert arm.reply(start) == "ok"
        for line in SERVO_SETTINGS:
            assert arm.reply(line) == "error:12", (start, line)
        assert arm.reply("F 20") == "ok"
        assert arm.reply("$D 500") == "ok"
        assert arm.reply("H") == "ok"
        arm.wait_status(lambda s: s.state == "Idle", 5, "at rest")
    arm.write(b"!")
    arm.wait_status(lambda s: s.state == "Stop", 5, "latched")
    for line in SERVO_SETTINGS:
        assert arm.reply(line) == "error:7", line
    assert arm.reply("$T 2 150.5") == "error:2"  # syntax comes before the state
    assert arm.reply("$T 9 0") == "error:7"  # the state before the value's range
    settings = [check_report(x) for x in arm.send("$S")[:-1]]
    assert "[SET|CH:2|MIN:-60|MAX:60|TRIM:0]" in settings
    assert "[SET|CH:1|MIN:-90|MAX:90|TRIM:0]" in settings
    assert arm.reply("$X") == "ok"
    # at rest: accepted ($L and $E first: neither leaves a trim easing, which would refuse
    # the next one)
    for line in reversed(SERVO_SETTINGS):
        assert arm.reply(line) == "ok", line
    settings = [check_report(x) for x in arm.send("$S")[:-1]]
    assert "[SET|CH:2|MIN:-60|MAX:60|TRIM:-25]" in settings


def test_gripper_command(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("G 0 F180") == "ok"
    st = arm.wait_status(lambda s: s.state == "Idle", 5, "the gripper")
    assert st.angles == [0, 0, 0, 0, 0, 0]


def test_crc_reference_value():
    assert crc8(b"123456789") == 0xF4


def test_banner_says_why_the_board_started(arm):
    arm.write(b"\x18")
    body = check_report(arm.readline())
    assert BANNER.fullmatch(body)
    # the simulated arm was just powered on; the emulated UNO was reset by the port's DTR
    assert body.endswith({"sim": "|RST:power-on]", "firmware": "|RST:reset-pin]"}[arm.kind])


def test_p_while_powered_moves_there_at_the_sticky_speed(arm):
    assert arm.reply("P 0 0 0 0 0 45") == "ok"
    assert arm.reply("F 90") == "ok"
    assert arm.reply("P 30 -20 10 0 0 60") == "ok"  # already pulsing: a move, never a jump
    st = arm.status()
    assert st.state == "Move" and st.targets == [30, -20, 10, 0, 0, 60]
    assert 0 <= st.angles[0] < 30
    st = arm.wait_status(lambda s: s.state == "Idle", 5, "the move to finish")
    assert st.angles == [30, -20, 10, 0, 0, 60]
    arm.write(b"!")
    arm.wait_status(lambda s: s.state == "Stop", 3, "Stop")
    assert arm.reply("P 0 0 0 0 0 45") == "error:7"  # latched: refused like any motion
