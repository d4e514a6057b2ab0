"""Helpers shared by the teach/replay tests (D2): a ready PendantClient and polling."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from app.client import PendantClient
from tests.support.server import ServerProcess, wait_for


def ready_client(srv: ServerProcess, client_id: str = "teach-test") -> PendantClient:
    """A client holding control of a confirmed, idle, not E-stopped arm."""
    arm = PendantClient(srv.url, client_id=client_id, token=srv.token)
    arm.control("takeover")
    if arm.program_status()["program"]:
        arm.stop_program()
    if arm.state()["estop"]:
        arm.reset()
    if not arm.state()["confirmed"]:
        arm.confirm()
    wait_for(lambda: arm.state()["mode"] == "idle", timeout=10, what="mode idle")
    return arm


@contextmanager
def program_client(srv: ServerProcess, client_id: str) -> Iterator[PendantClient]:
    """A ready client whose program, if one is still running at the end, is stopped."""
    client = ready_client(srv, client_id)
    try:
        yield client
    finally:
        if client.program_status()["program"]:
            client.stop_program()
        client.close()


def near(a, b, tol: float = 0.6) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def wait_joints(arm: PendantClient, joints, timeout: float = 20.0, tol: float = 0.6) -> dict:
    def there():
        state = arm.state()
        return state if near(state["joints"], joints, tol) else None

    return wait_for(there, timeout=timeout, what=f"arm at {joints}")


def big_import(tag: str, n: int = 20_000) -> dict:
    """An armpendant/1 export of ``n`` positions (for the loop-under-load tests)."""
    rows = [
        {"name": f"{tag}-{i}", "joints": [i % 10, 1.5, 2.25, 3.0, 4.0], "gripper": 10.0}
        for i in range(n)
    ]
    return {"format": "armpendant/1", "positions": rows, "programs": []}
