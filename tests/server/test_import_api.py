"""POST /import on a real server: size limits (413/422) and field checks, nothing lost."""

from __future__ import annotations

import itertools
import json

import httpx
import pytest

from app.server.store import IMPORT_MAX_POSITIONS
from app.server.transfer import IMPORT_MAX_BYTES
from tests.support.server import confirmed_client

_n = itertools.count()
Q = [1.0, 2.0, 3.0, 4.0, 5.0]


@pytest.fixture(scope="module")
def arm(server) -> httpx.Client:
    c = confirmed_client(server, "importer")
    c.timeout = httpx.Timeout(120.0)
    return c


def _saved(arm: httpx.Client) -> dict:
    r = arm.get("/export")
    assert r.status_code == 200
    return r.json()


def _error(r: httpx.Response, status: int) -> dict:
    assert r.status_code == status, r.text
    return r.json()["error"]


def test_a_body_over_the_limit_is_413_before_it_is_read(arm):
    before = _saved(arm)
    body = b'{"positions": [' + b" " * IMPORT_MAX_BYTES + b"]}"
    headers = {"Content-Type": "application/json"}
    err = _error(arm.post("/import", content=body, headers=headers), 413)
    assert err["code"] == "too_large" and err["allowed"] == {"max_bytes": IMPORT_MAX_BYTES}
    assert str(IMPORT_MAX_BYTES) in err["message"]

    def chunks():  # no Content-Length: the server stops reading once past the limit
        yield b'{"positions": ['
        for _ in range(IMPORT_MAX_BYTES // 2**20 + 2):
            yield b" " * 2**20
        yield b"]}"

    r = arm.post("/import", content=chunks(), headers=headers)
    assert _error(r, 413)["allowed"] == {"max_bytes": IMPORT_MAX_BYTES}
    assert _saved(arm) == before


def test_too_many_positions_is_422_saying_the_limit(arm):
    before = _saved(arm)
    rows = [{"name": f"many-{i}", "joints": Q} for i in range(IMPORT_MAX_POSITIONS + 1)]
    err = _error(arm.post("/import", json={"positions": rows}), 422)
    assert err["code"] == "validation"
    assert f"at most {IMPORT_MAX_POSITIONS}" in err["message"]
    assert err["allowed"]["max_positions"] == IMPORT_MAX_POSITIONS
    assert _saved(arm) == before


def test_gripper_out_of_range_is_refused_and_nothing_is_lost(arm):
    name = f"keep-{next(_n)}"
    r = arm.post("/positions", json={"name": name, "joints": Q, "gripper": 20})
    assert r.status_code == 201, r.text
    before = _saved(arm)
    data = {
        "format": "armpendant/1",
        "positions": [
            {"name": name, "joints": [0.0] * 5, "gripper": 30},  # would replace it
            {"name": f"new-{next(_n)}", "joints": Q, "gripper": 5000},
        ],
        "on_conflict": "replace",
    }
    err = _error(arm.post("/import", json=data), 422)
    assert err["code"] == "joint_limit"
    assert "positions[1].gripper 5000" in err["message"]
    assert len(err["allowed"]["gripper"]) == 2
    assert _saved(arm) == before


def test_unknown_format_is_refused_naming_the_allowed_one(arm):
    before = _saved(arm)
    data = {"format": "someone-else/7", "positions": [{"name": f"f-{next(_n)}", "joints": Q}]}
    err = _error(arm.post("/import", json=data), 422)
    assert "format 'someone-else/7'" in err["message"]
    assert err["allowed"] == {"format": ["armpendant/1"]}
    assert _saved(arm) == before


def test_malformed_bodies_are_422(arm):
    before = _saved(arm)
    headers = {"Content-Type": "application/json"}
    for body in (b"{not json", json.dumps({"positions": 5}).encode(), b'{"on_conflict": "merge"}'):
        err = _error(arm.post("/import", content=body, headers=headers), 422)
        assert err["code"] == "validation" and err["message"], body
    assert _saved(arm) == before
