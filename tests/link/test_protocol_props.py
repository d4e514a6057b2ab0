"""Property tests (hypothesis): every command round-trips through the arm's interpreter, and
corruption of a line is rejected without changing anything."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from app.link import protocol as p
from app.link.channels import load_channels
from app.link.crc import crc8, split_crc, with_crc
from app.link.sim import SimArm

CHANNELS = load_channels()
HOME = [c.home for c in CHANNELS]


def tenths(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.integers(int(lo * 10), int(hi * 10)).map(lambda t: t / 10)


joint_values = st.tuples(*(tenths(c.min_deg, c.max_deg) for c in CHANNELS[:5])).map(list)
grip_value = tenths(CHANNELS[5].min_deg, CHANNELS[5].max_deg)
speeds = tenths(1, 180)


def powered_arm() -> SimArm:
    arm = SimArm(line_time_s=0)
    assert arm.execute(p.line(p.power_up_body(HOME))[:-1]) == ["ok"]
    return arm


def snapshot(arm: SimArm) -> tuple:
    return (
        arm.state,
        list(arm.current),
        list(arm.targets),
        arm.sticky,
        arm.deadman_ms,
        arm.report_ms,
        list(arm.trims),
        list(arm.limits),
        arm.powered,
    )


def test_crc_check_value() -> None:
    assert crc8(b"123456789") == 0xF4
    assert crc8("") == 0
    assert with_crc("M 0 0 0 0 0") == f"M 0 0 0 0 0*{crc8(b'M 0 0 0 0 0'):02X}"
    assert split_crc(b"$I") == (b"$I", None)
    assert split_crc(with_crc("$I").encode()) == (b"$I", True)
    assert split_crc(with_crc("$I").lower().encode())[1] is False


@settings(deadline=None)
@given(st.integers(-99999, 99999))
def test_number_format_round_trips(t: int) -> None:
    text = p.fmt(t / 10)
    assert p.parse_number(text) == t / 10
    assert not text.endswith(".0") and text != "-0"


@settings(deadline=None)
@given(joint_values, st.one_of(st.none(), grip_value), st.one_of(st.none(), speeds))
def test_move_round_trips(q, g, v) -> None:
    arm = powered_arm()
    wire = p.line(p.move_body(q, g, v))
    assert len(wire) <= p.MAX_LINE
    assert arm.execute(wire[:-1]) == ["ok"]
    assert arm.targets[:5] == q
    assert arm.targets[5] == (HOME[5] if g is None else g)


@settings(deadline=None)
@given(joint_values)
def test_jog_and_power_round_trip(q) -> None:
    arm = powered_arm()
    assert arm.execute(p.line(p.jog_body(q))[:-1]) == ["ok"]
    assert arm.targets[:5] == q and arm.state == "Jog"
    arm2 = SimArm(line_time_s=0)
    assert arm2.execute(p.line(p.power_up_body([*q, 10]))[:-1]) == ["ok"]
    assert arm2.current == [*q, 10] and arm2.state == "Idle"


@settings(deadline=None)
@given(grip_value, st.one_of(st.none(), speeds), speeds)
def test_gripper_and_speed_round_trip(g, v, sticky) -> None:
    arm = powered_arm()
    assert arm.execute(p.line(p.gripper_body(g, v))[:-1]) == ["ok"]
    assert arm.targets[5] == g
    assert arm.execute(p.line(p.speed_body(sticky))[:-1]) == ["ok"]
    assert arm.sticky == sticky


@settings(deadline=None)
@given(
    st.sampled_from(p.STATES),
    st.lists(tenths(-180, 180), min_size=12, max_size=12),
    st.integers(0, 65535),
)
def test_status_round_trips(state, values, seq) -> None:
    text = p.status_line(state, values[:6], values[6:], seq)
    body = p.verified(text.encode())
    assert body is not None
    status = p.parse_status(body)
    assert status == p.ArmStatus(state, tuple(values[:6]), tuple(values[6:]), seq)


def _command_lines() -> st.SearchStrategy[bytes]:
    return st.one_of(
        st.builds(lambda q, g, v: p.line(p.move_body(q, g, v)), joint_values, grip_value, speeds),
        joint_values.map(lambda q: p.line(p.jog_body(q))),
        st.builds(lambda g, v: p.line(p.gripper_body(g, v)), grip_value, speeds),
        speeds.map(lambda v: p.line(p.speed_body(v))),
        st.just(p.line("H")),
        st.just(p.line("$R 100")),
        st.just(p.line("$T 3 -20")),
        st.just(p.line("$L 2 -30 30.5")),
    )


@settings(max_examples=400, deadline=None)
@given(_command_lines(), st.data())
def test_any_single_byte_corruption_is_refused(wire: bytes, data) -> None:
    """CRC-8 catches every error confined to one byte: the line is refused, nothing changes."""
    raw = bytearray(wire[:-1])
    i = data.draw(st.integers(0, len(raw) - 1))
    new = data.draw(st.integers(0, 255).filter(lambda b: b not in (raw[i], 0x0A)))
    raw[i] = new
    arm = powered_arm()
    before = snapshot(arm)
    reply = arm.execute(bytes(raw))
    assert len(reply) == 1 and reply[0].startswith("error:"), (bytes(raw), reply)
    assert snapshot(arm) == before


@settings(max_examples=300, deadline=None)
@given(_command_lines(), st.data())
def test_any_burst_up_to_8_bits_is_refused(wire: bytes, data) -> None:
    raw = bytearray(wire[:-1])
    start = data.draw(st.integers(0, len(raw) * 8 - 8))
    pattern = data.draw(st.integers(1, 255)) | 1  # burst starts with a flipped bit
    value = int.from_bytes(raw, "big") ^ (pattern << (len(raw) * 8 - 8 - start))
    bad = value.to_bytes(len(raw), "big")
    if b"\n" in bad:
        return  # that would be two lines on the wire
    arm = powered_arm()
    before = snapshot(arm)
    reply = arm.execute(bad)
    assert reply[-1].startswith("error:"), (bad, reply)
    assert snapshot(arm) == before


def test_dropped_or_inserted_bytes_are_refused_at_least_99_percent() -> None:
    """A CRC-8 cannot catch every dropped/inserted byte (a 1-in-256 collision is possible), but
    with the syntax checks on top the arm refuses nearly all of them."""
    rng = random.Random(7)
    accepted = total = 0
    for _ in range(150):
        q = [rng.randint(int(c.min_deg * 10), int(c.max_deg * 10)) / 10 for c in CHANNELS[:5]]
        raw = p.line(p.jog_body(q))[:-1]
        variants = [raw[:i] + raw[i + 1 :] for i in range(len(raw))]
        variants += [
            raw[:i] + bytes([rng.choice(b"0123456789 .-")]) + raw[i:] for i in range(len(raw))
        ]
        for v in variants:
            arm = powered_arm()
            total += 1
            accepted += arm.execute(v) == ["ok"]
    assert accepted / total < 0.01, (accepted, total)
