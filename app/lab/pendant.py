"""How a pendant carries its lab bridge: built from the settings in the app's lifespan, and
``GET /api/v1/lab``, the lab link as this pendant sees it."""

from __future__ import annotations

from collections.abc import Callable

from fastapi import APIRouter, Request

router = APIRouter(prefix="/api/v1", tags=["lab"])


def bridge_for(settings, ctl, runner: Callable[[], object]):
    """The bridge ``--mqtt`` asked for (not started yet), else None."""
    cfg = getattr(settings, "mqtt", None)
    if cfg is None:
        return None
    from .bridge import LabBridge  # aiomqtt only when the lab link is on

    return LabBridge(ctl, runner, cfg)


@router.get("/lab")
async def lab_link(request: Request) -> dict:
    """``status``: off (no ``--mqtt``), connecting, up or down (with ``error``: why, and
    ``retry_in_s``); ``broker``, ``arm``, ``since`` (s since the epoch)."""
    bridge = getattr(request.app.state, "lab", None)
    if bridge is None:
        return {"status": "off", "broker": None, "arm": None}
    return bridge.health()
