"""Property test: no generated request to the teach endpoints gets a 5xx (schemathesis), and
every refusal has the documented error shape."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

TEACH_PATHS = r"^/api/v1/(positions|programs|program|export|import)"


@pytest.fixture(scope="module")
def teach_operations(server):
    schema = schemathesis.openapi.from_url(server.url + "/openapi.json")
    ops = [r.ok() for r in schema.include(path_regex=TEACH_PATHS).get_all_operations()]
    assert len(ops) >= 15
    return ops


def test_teach_endpoints_never_fail_with_5xx(teach_operations, server):
    headers = {"X-Client-Id": "fuzz"}
    if server.token:
        headers["Authorization"] = f"Bearer {server.token}"
    for op in teach_operations:

        @given(case=op.as_strategy())
        @settings(
            max_examples=20, deadline=None, suppress_health_check=list(HealthCheck), database=None
        )
        def check(case):
            resp = case.call(headers=headers, timeout=10)
            assert resp.status_code < 500, f"{case.method} {case.formatted_path}: {resp.text}"
            if resp.status_code >= 400:
                assert set(resp.json()["error"]) == {"code", "message", "allowed"}

        check()
