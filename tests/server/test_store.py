"""The SQLite store on a real file: CRUD, validation, programs, settings, import/export."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from app.server.store import (
    NAME_MAX,
    SCHEMA_VERSION,
    Conflict,
    Invalid,
    NotFound,
    Step,
    Store,
)

Q0 = [0.0, 0.0, 0.0, 0.0, 0.0]
Q1 = [10.0, -20.0, 30.0, 5.0, 45.0]


@pytest.fixture
def store(tmp_path):
    s = Store(tmp_path)
    yield s
    s.close()


def test_file_is_wal_full_sync_and_versioned(store, tmp_path):
    assert store.path == tmp_path / Store.FILENAME
    assert store.path.exists()
    assert store._read("PRAGMA journal_mode")[0][0] == "wal"
    assert store._read("PRAGMA synchronous")[0][0] == 2  # FULL
    assert store.version == SCHEMA_VERSION
    assert store.integrity_check() == "ok"


def test_position_crud_and_reopen(tmp_path):
    s = Store(tmp_path)
    a = s.add_position("  home ", Q0, gripper=40)
    b = s.add_position("pick", Q1)
    assert a.name == "home" and a.gripper == 40.0 and a.order < b.order
    assert s.get_position(b.id).joints == Q1
    s.update_position(b.id, name="pick up", joints=Q0)
    s.update_position(a.id, gripper=None)
    s.close()
    s = Store(tmp_path)
    got = {p.name: p for p in s.list_positions()}
    assert set(got) == {"home", "pick up"}
    assert got["home"].gripper is None and got["pick up"].joints == Q0
    s.delete_position(a.id)
    assert [p.name for p in s.list_positions()] == ["pick up"]
    with pytest.raises(NotFound):
        s.get_position(a.id)
    s.close()


@pytest.mark.parametrize("name", ["", "   ", "x" * (NAME_MAX + 1), 7, None])
def test_bad_names_are_refused(store, name):
    with pytest.raises(Invalid) as err:
        store.add_position(name, Q0)
    assert err.value.allowed == {"length": [1, NAME_MAX]}


def test_longest_name_is_fine(store):
    assert store.add_position(" " + "x" * NAME_MAX + " ", Q0).name == "x" * NAME_MAX


@pytest.mark.parametrize(
    "joints",
    [
        [0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0],
        [0, 0, "a", 0, 0],
        [0, 0, float("nan"), 0, 0],
        "zeros",
        [True, 0, 0, 0, 0],
    ],
)
def test_bad_joints_are_refused(store, joints):
    with pytest.raises(Invalid):
        store.add_position("p", joints)
    assert store.list_positions() == []


def test_duplicate_names_conflict_case_insensitively(store):
    a = store.add_position("Home", Q0)
    with pytest.raises(Conflict) as err:
        store.add_position("home ", Q1)
    assert err.value.status == 409 and "Home" in err.value.allowed["taken_names"]
    b = store.add_position("other", Q1)
    with pytest.raises(Conflict):
        store.update_position(b.id, name="HOME")
    store.update_position(a.id, name="home")  # renaming to itself (other case) is fine
    assert store.get_position(a.id).name == "home"


def test_reorder(store):
    ids = [store.add_position(n, Q0).id for n in "abcd"]
    store.reorder_positions([ids[3], ids[1]])
    assert [p.name for p in store.list_positions()] == ["d", "b", "a", "c"]
    with pytest.raises(Invalid):
        store.reorder_positions([ids[0], ids[0]])
    with pytest.raises(Invalid) as err:
        store.reorder_positions([999])
    assert err.value.allowed == {"ids": [ids[3], ids[1], ids[0], ids[2]]}


def _program_steps(a, b):
    return [
        {"type": "move", "position_id": a, "kind": "joint", "speed_percent": 50},
        {"type": "gripper", "action": "close"},
        {"type": "wait", "seconds": 0.25},
        {"type": "move", "position_id": b, "kind": "linear"},
        {"type": "gripper", "angle": 30},
    ]


def test_program_save_replace_delete(store):
    a, b = store.add_position("a", Q0), store.add_position("b", Q1)
    prog = store.save_program(" pick ", _program_steps(a.id, b.id), loops=3)
    got = store.get_program(prog.id)
    assert got.name == "pick" and got.loops == 3
    assert [s.to_dict() for s in got.steps] == _program_steps(a.id, b.id)
    assert got.steps[3].speed_percent is None
    store.save_program("pick2", [{"type": "wait", "seconds": 1}], loops=0, program_id=prog.id)
    got = store.get_program(prog.id)
    assert got.name == "pick2" and got.loops == 0 and len(got.steps) == 1
    assert store.programs_using(a.id) == []
    store.delete_program(prog.id)
    assert store.list_programs() == []
    with pytest.raises(NotFound):
        store.delete_program(prog.id)
    with pytest.raises(NotFound):
        store.save_program("x", [], program_id=prog.id)


def test_position_used_by_program_cannot_be_deleted(store):
    a, b = store.add_position("a", Q0), store.add_position("b", Q1)
    store.save_program("zeta", _program_steps(a.id, b.id))
    store.save_program("alpha", [{"type": "move", "position_id": a.id}])
    with pytest.raises(Conflict) as err:
        store.delete_position(a.id)
    assert err.value.allowed == {"programs": ["alpha", "zeta"]}
    assert "alpha" in err.value.message and "zeta" in err.value.message
    assert store.get_position(a.id).name == "a"


@pytest.mark.parametrize(
    "step, words",
    [
        ({"type": "jump"}, "type"),
        ({"type": "move"}, "position_id"),
        ({"type": "move", "position_id": 1, "kind": "circular"}, "kind"),
        ({"type": "move", "position_id": 1, "speed_percent": 0}, "1..100"),
        ({"type": "move", "position_id": 1, "speed_percent": 101}, "1..100"),
        ({"type": "gripper"}, "exactly one"),
        ({"type": "gripper", "action": "open", "angle": 3}, "exactly one"),
        ({"type": "gripper", "action": "squeeze"}, "open or close"),
        ({"type": "wait", "seconds": -1}, "outside"),
        ({"type": "wait"}, "seconds"),
    ],
)
def test_bad_steps_are_refused(store, step, words):
    store.add_position("a", Q0)
    with pytest.raises(Invalid) as err:
        store.save_program("p", [{"type": "wait", "seconds": 0}, step])
    assert "step 2" in err.value.message and words in err.value.message
    assert store.list_programs() == []


def test_program_with_unknown_position_is_refused(store):
    a = store.add_position("a", Q0)
    with pytest.raises(Invalid) as err:
        store.save_program("p", [{"type": "move", "position_id": a.id + 1}])
    assert err.value.allowed == {"position_ids": [a.id]}
    assert store.list_programs() == []


def test_program_name_conflict_and_loops(store):
    store.save_program("p", [])
    with pytest.raises(Conflict):
        store.save_program("P", [])
    for loops in (-1, 1.5, True, 10**9):
        with pytest.raises(Invalid):
            store.save_program("q", [], loops=loops)


def test_settings_roundtrip(tmp_path):
    s = Store(tmp_path)
    assert s.get_setting("last_pose") is None
    assert s.get_setting("last_pose", [1]) == [1]
    s.set_setting("last_pose", {"joints": Q1, "gripper": 30})
    s.set_setting("speed", 40)
    s.set_setting("speed", 60)
    s.close()
    s = Store(tmp_path)
    assert s.get_setting("last_pose") == {"joints": Q1, "gripper": 30}
    assert s.get_setting("speed") == 60
    s.close()


def test_export_import_roundtrip(tmp_path):
    src = Store(tmp_path / "a.db")
    a, b = src.add_position("a", Q0, 20), src.add_position("b", Q1)
    src.save_program("pick", _program_steps(a.id, b.id), loops=2)
    data = src.export_data()
    assert data["programs"][0]["steps"][0]["position"] == "a"
    dst = Store(tmp_path / "b.db")
    dst.add_position("filler", Q1)  # ids differ in the target
    report = dst.import_data(data)
    assert report["positions"]["added"] == 2 and report["programs"]["added"] == 1
    prog = dst.find_program("pick")
    ids = {p.name: p.id for p in dst.list_positions()}
    assert prog.steps[0].position_id == ids["a"] and prog.steps[3].position_id == ids["b"]
    again = dst.export_data()
    assert again["programs"] == data["programs"]
    assert [p for p in again["positions"] if p["name"] != "filler"] == data["positions"]


def _snapshot(store):
    return store.export_data(), [p.id for p in store.list_positions()]


def test_failed_import_changes_nothing(store):
    a = store.add_position("a", Q0)
    store.save_program("pick", [{"type": "move", "position_id": a.id}])
    before = _snapshot(store)
    bad_inputs = [
        {"positions": [{"name": "new", "joints": Q1}, {"name": "a", "joints": Q1}]},  # conflict
        {"positions": [{"name": "new", "joints": Q1}, {"name": "bad", "joints": [1, 2]}]},
        {
            "positions": [{"name": "new", "joints": Q1}],
            "programs": [{"name": "p2", "steps": [{"type": "move", "position": "ghost"}]}],
        },
        {
            "positions": [{"name": "new", "joints": Q1}],
            "programs": [{"name": "pick", "steps": []}],
        },  # program conflict
        {"positions": "nope"},
        {"programs": [{"name": "x", "loops": -3, "steps": []}]},
    ]
    for bad in bad_inputs:
        with pytest.raises((Invalid, Conflict)):
            store.import_data(bad)
        assert _snapshot(store) == before, bad

    def refuse(joints, where):
        raise Invalid(f"{where}: outside limits")

    with pytest.raises(Invalid):
        store.import_data({"positions": [{"name": "z", "joints": Q1}]}, check_joints=refuse)
    assert _snapshot(store) == before


def test_import_conflict_modes(store):
    a = store.add_position("a", Q0, 10)
    store.save_program("pick", [{"type": "move", "position_id": a.id}])
    data = {
        "positions": [{"name": "A", "joints": Q1, "gripper": 50}, {"name": "b", "joints": Q1}],
        "programs": [{"name": "pick", "loops": 4, "steps": [{"type": "wait", "seconds": 1}]}],
    }
    report = store.import_data(data, on_conflict="skip")
    assert report["positions"] == {"added": 1, "replaced": 0, "skipped": 1}
    assert store.get_position(a.id).joints == Q0
    assert store.find_program("pick").loops == 1
    report = store.import_data(data, on_conflict="replace")
    assert report["positions"] == {"added": 0, "replaced": 2, "skipped": 0}
    assert store.get_position(a.id).joints == Q1 and store.get_position(a.id).gripper == 50
    assert store.find_program("pick").loops == 4
    with pytest.raises(Invalid) as err:
        store.import_data(data, on_conflict="merge")
    assert err.value.allowed == {"on_conflict": ["error", "replace", "skip"]}


V1_ONLY = 1


def test_migration_from_v1_keeps_data(tmp_path):
    from app.server import store as store_mod

    path = tmp_path / "old.db"
    conn = store_mod.connect(path)
    assert store_mod.migrate(conn, target=V1_ONLY) == 1
    conn.execute(
        "INSERT INTO positions (name, joints, gripper, ord, updated) "
        "VALUES ('old', '[1, 2, 3, 4, 5]', NULL, 1, 0)"
    )
    conn.close()
    s = Store(path)
    assert s.version == SCHEMA_VERSION
    assert s.find_position("old").joints == [1, 2, 3, 4, 5]
    indexes = {r[0] for r in s._read("SELECT name FROM sqlite_master WHERE type='index'")}
    assert "program_steps_position" in indexes
    versions = [r[0] for r in s._read("SELECT version FROM schema_version ORDER BY version")]
    assert versions == list(range(1, SCHEMA_VERSION + 1))
    s.close()


def test_newer_schema_is_refused(tmp_path):
    from app.server.store import SchemaTooNew

    Store(tmp_path).close()
    conn = sqlite3.connect(tmp_path / Store.FILENAME)
    conn.execute("INSERT INTO schema_version VALUES (99, 0)")
    conn.commit()
    conn.close()
    with pytest.raises(SchemaTooNew, match="v99"):
        Store(tmp_path)


def test_step_dict_shapes():
    assert Step.from_dict({"type": "move", "position_id": 3}).to_dict() == {
        "type": "move",
        "position_id": 3,
        "kind": "joint",
    }
    assert Step.from_dict({"type": "gripper", "angle": 30}).angle == 30.0


@pytest.mark.parametrize("name", ["a\x00b", "tab\tinside", "lone \ud800 surrogate", "nl\nx"])
def test_names_with_control_characters_are_refused(store, name):
    with pytest.raises(Invalid, match="control characters"):
        store.add_position(name, Q0)


def test_huge_ids_are_simply_not_found(store):
    for big in (2**63, 10**30, -1):
        with pytest.raises(NotFound):
            store.get_position(big)
        with pytest.raises(NotFound):
            store.get_program(big)
        with pytest.raises(NotFound):
            store.delete_position(big)
    with pytest.raises(Invalid):
        store.reorder_positions([10**30])
    with pytest.raises(Invalid):
        store.save_program("p", [{"type": "move", "position_id": 10**30}])


DATA = Path(__file__).parent.parent / "data"


def _old_file(tmp_path):
    """The SQLite file armpendant wrote before the store was split (commit a99dcb0: schema v2,
    every step row carrying every field of every step type), restored from its dump."""
    path = tmp_path / "old.sqlite3"
    conn = sqlite3.connect(path)
    conn.executescript((DATA / "store_v2_a99dcb0.sql").read_text())
    conn.close()
    return path


OLD_STEPS = [
    {"type": "move", "position_id": 1, "kind": "joint"},
    {"type": "move", "position_id": 2, "kind": "linear", "speed_percent": 40.0},
    {"type": "gripper", "action": "close"},
    {"type": "wait", "seconds": 0.25},
    {"type": "move", "position_id": 3, "kind": "joint", "speed_percent": 75.5},
    {"type": "gripper", "angle": 30.0},
    {"type": "gripper", "action": "open"},
]


def test_a_file_written_by_the_old_store_keeps_everything(tmp_path):
    path = _old_file(tmp_path)
    s = Store(path)
    assert s.version == SCHEMA_VERSION and s.integrity_check() == "ok"
    assert [(p.id, p.name, p.joints, p.gripper) for p in s.list_positions()] == [
        (1, "home", [0.0] * 5, 40.0),
        (2, "pick", [30.5, -20.0, 45.0, 0.0, 10.0], None),
        (3, "place", [-30.0, 10.0, 20.0, 5.0, -15.0], None),
    ]
    prog = s.find_program("pick and place")
    assert prog.loops == 3 and [st.to_dict() for st in prog.steps] == OLD_STEPS
    assert s.find_program("forever").to_dict()["steps"] == [{"type": "wait", "seconds": 1.0}]
    assert s.get_setting("last_pose") == {"joints": [1, 2, 3, 4, 5], "gripper": 30}
    with pytest.raises(Conflict):  # the old rows still index the positions they use
        s.delete_position(2)
    # rewriting an old program stores the new row shape; both read back the same
    s.save_program("pick and place", prog.steps, loops=3, program_id=prog.id)
    s.close()
    s = Store(path)
    assert [st.to_dict() for st in s.get_program(prog.id).steps] == OLD_STEPS
    assert s.export_data() == json.loads((DATA / "export_armpendant1.json").read_text())
    s.close()


def test_an_export_of_the_old_store_imports(store):
    report = store.import_data(json.loads((DATA / "export_armpendant1.json").read_text()))
    assert report["positions"]["added"] == 3 and report["programs"]["added"] == 2
    ids = {p.name: p.id for p in store.list_positions()}
    steps = [st.to_dict() for st in store.find_program("pick and place").steps]
    assert [st.get("position_id") for st in steps] == [
        ids["home"], ids["pick"], None, None, ids["place"], None, None
    ]  # fmt: skip


def test_a_stored_program_reads_its_steps_one_at_a_time(store):
    """A 100,000-step program is read as its rows; a step is parsed when it is used (built all
    at once, the step objects set off full garbage collections that held the event loop)."""
    a = store.add_position("a", [0, 0, 0, 0, 0])
    b = store.add_position("b", [10, 0, 0, 0, 0])
    steps = [{"type": "move", "position_id": a.id}, {"type": "wait", "seconds": 1}] * 50_000
    steps[-1] = {"type": "move", "position_id": b.id, "speed_percent": 40}
    prog = store.save_program("big", steps)
    got = store.get_program(prog.id)
    assert len(got.steps) == 100_000
    assert got.steps[1].to_dict() == {"type": "wait", "seconds": 1.0}
    assert got.steps[-1].position_id == b.id and got.steps[-1].speed_percent == 40
    assert [s.type for s in got.steps[:3]] == ["move", "wait", "move"]
    assert got.steps == store.get_program(prog.id).steps
    assert store.program_position_ids(prog.id) == {a.id, b.id}
    with pytest.raises(IndexError):
        got.steps[100_000]


def test_the_revision_changes_with_every_change_a_view_must_follow(store):
    seen = [store.revision()]

    def changed() -> None:
        now = store.revision()
        assert now != seen[-1]
        seen.append(now)

    a = store.add_position("a", [0, 0, 0, 0, 0])
    changed()
    store.update_position(a.id, joints=[5, 0, 0, 0, 0])
    changed()
    prog = store.save_program("p", [{"type": "move", "position_id": a.id}])
    changed()
    store.save_program("p2", [{"type": "wait", "seconds": 2}], program_id=prog.id)
    changed()
    assert store.program_names() == [(prog.id, "p2")]
    store.delete_program(prog.id)
    changed()
    store.delete_position(a.id)
    changed()
    assert store.revision() == seen[-1]  # and nothing changed: the same
