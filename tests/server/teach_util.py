"""Helpers shared by the teach/replay tests (D2): a ready PendantClient and polling."""

from __future__ import annotations

from app.client import PendantClient

from .conftest import ServerProcess, wait_for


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


def near(a, b, tol: float = 0.6) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def wait_joints(arm: PendantClient, joints, timeout: float = 20.0, tol: float = 0.6) -> dict:
    def there():
        state = arm.state()
        return state if near(state["joints"], joints, tol) else None

    return wait_for(there, timeout=timeout, what=f"arm at {joints}")
