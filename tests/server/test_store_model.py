"""Stateful property test: the store behaves like a simple in-memory model across random
teach/edit/delete/reorder/program operations, refusals, and reopening the file."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from app.server.store import Conflict, Invalid, Store

NAMES = st.sampled_from(["home", "Home", "pick", "place", " pick ", "a", "b", "c"])
JOINTS = st.lists(st.floats(-90, 90, allow_nan=False), min_size=5, max_size=5)


class StoreModel(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.dir = tempfile.TemporaryDirectory()
        self.store = Store(Path(self.dir.name))
        self.positions: dict[int, dict] = {}  # id -> {"name", "joints"}
        self.order: list[int] = []
        self.programs: dict[int, dict] = {}  # id -> {"name", "uses": [ids]}

    def teardown(self) -> None:
        self.store.close()
        self.dir.cleanup()

    def _taken(self, table: dict, name: str, own: int | None = None) -> bool:
        key = name.strip().lower()
        return any(v["name"].lower() == key and i != own for i, v in table.items())

    @rule(name=NAMES, joints=JOINTS)
    def add(self, name, joints):
        if self._taken(self.positions, name):
            try:
                self.store.add_position(name, joints)
            except Conflict:
                return
            raise AssertionError("duplicate name accepted")
        pos = self.store.add_position(name, joints)
        self.positions[pos.id] = {"name": name.strip(), "joints": joints}
        self.order.append(pos.id)

    @precondition(lambda self: self.positions)
    @rule(data=st.data(), name=NAMES)
    def rename(self, data, name):
        pid = data.draw(st.sampled_from(sorted(self.positions)))
        if self._taken(self.positions, name, pid):
            try:
                self.store.update_position(pid, name=name)
            except Conflict:
                return
            raise AssertionError("rename onto a taken name accepted")
        self.store.update_position(pid, name=name)
        self.positions[pid]["name"] = name.strip()

    @precondition(lambda self: self.positions)
    @rule(data=st.data())
    def delete(self, data):
        pid = data.draw(st.sampled_from(sorted(self.positions)))
        users = sorted(p["name"] for p in self.programs.values() if pid in p["uses"])
        if users:
            try:
                self.store.delete_position(pid)
            except Conflict as exc:
                assert sorted(exc.allowed["programs"]) == users
                return
            raise AssertionError("deleted a position in use")
        self.store.delete_position(pid)
        del self.positions[pid]
        self.order.remove(pid)

    @precondition(lambda self: self.positions)
    @rule(data=st.data())
    def reorder(self, data):
        ids = data.draw(st.permutations(sorted(self.positions)))
        head = ids[: data.draw(st.integers(0, len(ids)))]
        self.store.reorder_positions(head)
        self.order = list(head) + [i for i in self.order if i not in head]

    @precondition(lambda self: self.positions)
    @rule(data=st.data(), name=NAMES)
    def save_program(self, data, name):
        uses = data.draw(st.lists(st.sampled_from(sorted(self.positions)), max_size=4))
        steps = [{"type": "move", "position_id": i} for i in uses]
        if self._taken(self.programs, name):
            try:
                self.store.save_program(name, steps)
            except Conflict:
                return
            raise AssertionError("duplicate program name accepted")
        prog = self.store.save_program(name, steps)
        self.programs[prog.id] = {"name": name.strip(), "uses": uses}

    @precondition(lambda self: self.programs)
    @rule(data=st.data())
    def delete_program(self, data):
        pid = data.draw(st.sampled_from(sorted(self.programs)))
        self.store.delete_program(pid)
        del self.programs[pid]

    @rule(
        bad=st.sampled_from(
            [
                {"positions": [{"name": "zz", "joints": [0] * 5}, {}]},
                {"programs": [{"name": "q", "steps": [{"type": "move"}]}]},
            ]
        )
    )
    def failed_import(self, bad):
        try:
            self.store.import_data(bad)
        except (Invalid, Conflict):
            return
        raise AssertionError("bad import accepted")

    @rule()
    def reopen(self):
        self.store.close()
        self.store = Store(Path(self.dir.name))

    @invariant()
    def matches_model(self):
        got = self.store.list_positions()
        assert [p.id for p in got] == self.order
        for p in got:
            assert p.name == self.positions[p.id]["name"]
            assert p.joints == self.positions[p.id]["joints"]
        progs = {p.id: p for p in self.store.list_programs()}
        assert set(progs) == set(self.programs)
        for pid, prog in progs.items():
            assert [s.position_id for s in prog.steps] == self.programs[pid]["uses"]


StoreModel.TestCase.settings = settings(max_examples=40, stateful_step_count=30, deadline=None)
test_store_behaves_like_the_model = StoreModel.TestCase
