"""schemathesis against the served OpenAPI schema: no generated request to the motion, state,
kinematics or health endpoints gets a server error, and every refusal has the error shape.
(The teach endpoints are fuzzed in test_teach_fuzz.py, the link's refusals tested in
test_link_switch.py.)"""

from __future__ import annotations

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

TEACH_PATHS = r"^/api/v1/(positions|programs|program|export|import)"
# POST /link/disconnect lets go of the arm (the health check then rightly says degraded) and
# POST /link probes ports: their refusals are tested in test_link_switch.py
NOT_FUZZED = TEACH_PATHS[:-1] + r"|link)"


@pytest.fixture(scope="module")
def motion_operations(server):
    schema = schemathesis.openapi.from_url(server.url + "/openapi.json")
    ops = [r.ok() for r in schema.exclude(path_regex=NOT_FUZZED).get_all_operations()]
    paths = {op.path for op in ops}
    assert {"/api/v1/move", "/api/v1/jog", "/api/v1/ik", "/api/v1/control", "/healthz"} <= paths
    return ops


@pytest.mark.parametrize("client_id", ["fuzz", None])
def test_motion_endpoints_never_fail_with_5xx(motion_operations, server, client_id):
    headers = {"X-Client-Id": client_id} if client_id else {}
    seen: dict[int, int] = {}
    for op in motion_operations:

        @given(case=op.as_strategy())
        @settings(
            max_examples=25, deadline=None, suppress_health_check=list(HealthCheck), database=None
        )
        def check(case):
            resp = case.call(headers=headers, timeout=10)
            seen[resp.status_code] = seen.get(resp.status_code, 0) + 1
            assert resp.status_code < 500, (
                f"{case.method} {case.formatted_path} {case.body!r}: {resp.text}"
            )
            if resp.status_code >= 400:
                assert set(resp.json()["error"]) == {"code", "message", "allowed"}, resp.text

        check()
    # the fuzzer reached both accepted and refused requests, and the server is still up
    assert any(code < 300 for code in seen) and any(400 <= code < 500 for code in seen)
    assert httpx.get(server.url + "/healthz").json()["status"] == "ok"
