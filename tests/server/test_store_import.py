"""Import on a real SQLite file: linear in its size, limited, and refused formats."""

from __future__ import annotations

import time

import pytest

from app.server.store import (
    EXPORT_FORMAT,
    IMPORT_MAX_POSITIONS,
    IMPORT_MAX_PROGRAMS,
    IMPORT_MAX_STEPS,
    Conflict,
    Invalid,
    Store,
)

Q = [1.0, 2.0, 3.0, 4.0, 5.0]
Q1 = [5.0, 4.0, 3.0, 2.0, 1.0]


def rows(tag: str, n: int) -> list[dict]:
    return [{"name": f"{tag}-{i}", "joints": Q, "gripper": 10.0} for i in range(n)]


def _cpu_import(tmp_path, tag: str, n: int) -> float:
    store = Store(tmp_path / f"{tag}.db")
    store.add_position("already", Q)
    t0 = time.process_time()  # CPU time: a busy machine stretches wall time, not this
    report = store.import_data({"positions": rows(tag, n)})
    spent = time.process_time() - t0
    assert report["positions"]["added"] == n
    assert len(store.list_positions()) == n + 1
    store.close()
    return spent


def test_import_of_10000_positions_is_linear_and_fast(tmp_path):
    # the best of three runs each: CPU time still wobbles on a busy machine (shared caches,
    # a collection landing in one run), and the least disturbed run is the import's own cost
    small = min(_cpu_import(tmp_path, f"small{i}", 2_500) for i in range(3))
    big = min(_cpu_import(tmp_path, f"big{i}", 10_000) for i in range(3))
    # the old import ran a MAX(ord) scan per row: 4x the rows took ~16x the time; linear is 4x
    assert big < 2.0, f"10,000 positions took {big:.2f} s of CPU"
    assert big / max(small, 1e-3) < 8, f"2,500: {small:.3f} s, 10,000: {big:.3f} s"


def test_import_keeps_order_and_names_ignore_ascii_case(tmp_path):
    store = Store(tmp_path)
    a = store.add_position("Alpha", Q)
    data = {"positions": [{"name": "b", "joints": Q}, {"name": "ALPHA", "joints": Q, "gripper": 7}]}
    with pytest.raises(Conflict):
        store.import_data(data)
    report = store.import_data(data, on_conflict="replace")["positions"]
    assert report == {"added": 1, "replaced": 1, "skipped": 0}
    listed = store.list_positions()
    assert [p.name for p in listed] == ["Alpha", "b"]
    assert [p.order for p in listed] == [1, 2] and listed[0].id == a.id
    assert listed[0].gripper == 7
    again = {"positions": [{"name": "c", "joints": Q}, {"name": "C", "joints": Q1}]}
    assert store.import_data(again, on_conflict="replace")["positions"]["added"] == 1
    assert store.find_position("c").joints == Q1  # the later entry of a repeated name wins
    store.close()


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"positions": rows("p", IMPORT_MAX_POSITIONS + 1)}, "positions"),
        ({"programs": [{"name": f"g{i}", "steps": []} for i in range(1001)]}, "programs"),
        (
            {"programs": [{"name": "big", "steps": [{"type": "wait", "seconds": 0}] * 200_001}]},
            "program steps",
        ),
    ],
)
def test_import_limits(tmp_path, data, field):
    store = Store(tmp_path)
    store.add_position("keep", Q)
    with pytest.raises(Invalid) as err:
        store.import_data(data)
    assert f" {field};" in err.value.message
    assert err.value.allowed == {
        "max_positions": IMPORT_MAX_POSITIONS,
        "max_programs": IMPORT_MAX_PROGRAMS,
        "max_steps": IMPORT_MAX_STEPS,
    }
    assert [p.name for p in store.list_positions()] == ["keep"]
    store.close()


def test_import_refuses_an_unknown_format(tmp_path):
    store = Store(tmp_path)
    with pytest.raises(Invalid) as err:
        store.import_data({"format": "other/2", "positions": rows("f", 1)})
    assert "format 'other/2'" in err.value.message
    assert err.value.allowed == {"format": [EXPORT_FORMAT]}
    assert store.list_positions() == []
    report = store.import_data({"format": EXPORT_FORMAT, "positions": rows("f", 1)})
    assert report["positions"]["added"] == 1
    store.close()


def test_import_gripper_check_names_the_field(tmp_path):
    store = Store(tmp_path)

    def check(angle: float, where: str) -> None:
        if angle > 180:
            raise Invalid(f"{where} {angle:g} is outside 0..180")

    data = {"positions": [*rows("g", 2), {"name": "bad", "joints": Q, "gripper": 5000}]}
    with pytest.raises(Invalid, match=r"positions\[2\]\.gripper 5000"):
        store.import_data(data, check_gripper=check)
    assert store.list_positions() == []
    store.close()
