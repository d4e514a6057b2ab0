"""What the routers share (not a router): the strict body base, the client dependencies, the
answer with the state, and the jog bodies the REST and the WebSocket both read.

A router imports from here, never from another router.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import Depends, Header, Request
from pydantic import BaseModel, ConfigDict, Field, Strict, model_validator

from .motion import JogSpec
from .security import check_client_id
from .values import JogScale


async def client_seen(
    request: Request, x_client_id: Annotated[str | None, Header(include_in_schema=False)] = None
) -> None:
    """Every request of the control holder keeps its control alive (see the grace release)."""
    ctl = getattr(request.app.state, "controller", None)
    if ctl is not None and x_client_id:
        ctl.client_seen(x_client_id)


class StrictBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)  # "10" is not a number


class Empty(StrictBody):
    pass


class JogIn(StrictBody):
    mode: Literal["joint", "cartesian"]
    axis: int | Literal["x", "y", "z", "pitch"] = Field(
        description="1..5 for a joint jog; x, y, z or pitch for a cartesian jog"
    )
    direction: Literal[1, -1]
    frame: Literal["base", "tool"] = "base"
    step: Annotated[float, Strict(), Field(gt=0, le=100, allow_inf_nan=False)] | None = Field(
        None, description="deg or mm for a fixed step; null: continuous (needs heartbeats)"
    )
    scale: JogScale = 1.0

    @model_validator(mode="after")
    def _axis_fits_mode(self) -> JogIn:
        if self.mode == "joint" and not (isinstance(self.axis, int) and 1 <= self.axis <= 5):
            raise ValueError("a joint jog needs axis 1..5")
        if self.mode == "cartesian" and isinstance(self.axis, int):
            raise ValueError("a cartesian jog needs axis x, y, z or pitch")
        return self

    def spec(self) -> JogSpec:
        return JogSpec(self.mode, self.axis, self.direction, self.frame, self.step, self.scale)


class HeartbeatIn(StrictBody):
    scale: JogScale | None = None


# --- dependencies -----------------------------------------------------------------------
# All async: FastAPI runs a plain ``def`` dependency in its thread pool, one thread hop per
# dependency on every request, the E-stop's too (milliseconds on a busy machine), and the
# controller would be touched off the event loop.


class Client(BaseModel):
    id: str
    name: str | None = None


async def _client(
    request: Request,
    x_client_id: Annotated[str | None, Header()] = None,
    x_client_name: Annotated[str | None, Header(max_length=64)] = None,
) -> Client:
    client = Client(id=check_client_id(x_client_id), name=x_client_name)
    request.app.state.controller.remember_name(client.id, client.name)
    return client


async def _ctl(request: Request):
    return request.app.state.controller


Ctl = Annotated[Any, Depends(_ctl)]
Who = Annotated[Client, Depends(_client)]


def ok_with_state(ctl, **result) -> dict:
    """A command's answer: ``ok``, what it returned, and the state after it."""
    return {"ok": True, **result, "state": ctl.snapshot()}
