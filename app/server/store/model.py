"""What the store holds (positions, programs) and the one check of each value it accepts.

Positions are checked by ``PositionData`` (pydantic, the same value types as the API's bodies,
``app/server/values.py``); program steps by their step type's model (``app/server/steps.py``).
A pydantic error becomes ``Invalid`` with a message naming the field and what is allowed.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, PlainValidator, ValidationError, WithJsonSchema
from pydantic_core import PydanticCustomError

from app.server.steps import (
    ID_MAX,
    WAIT_MAX_S,
    Step,
    StepInvalid,
    explain,
    parse_step,
    step_from_row,
)
from app.server.values import Angle, Joints

from .errors import Invalid

__all__ = ["ID_MAX", "WAIT_MAX_S"]

NAME_MAX = 64
N_JOINTS = 5
LOOPS_MAX = 100_000


def _check_name(value: Any) -> str:
    """1..64 characters after trimming, no control characters."""
    allowed = {"length": [1, NAME_MAX]}
    if not isinstance(value, str):
        raise PydanticCustomError("name", "must be a string", {"allowed": allowed})
    trimmed = value.strip()
    if not 1 <= len(trimmed) <= NAME_MAX:
        raise PydanticCustomError(
            "name",
            f"must be 1..{NAME_MAX} characters after trimming, got {len(trimmed)}",
            {"allowed": allowed},
        )
    bad = [c for c in trimmed if unicodedata.category(c) in ("Cc", "Cs")]
    if bad:
        raise PydanticCustomError(
            "name",
            f"must not contain control characters or lone surrogates, found {bad[0]!r}",
            {"allowed": {**allowed, "characters": "printable text"}},
        )
    return trimmed


Name = Annotated[
    str,
    PlainValidator(_check_name),
    WithJsonSchema({"type": "string", "minLength": 1, "maxLength": NAME_MAX}),
]
Loops = Annotated[int, Field(ge=0, le=LOOPS_MAX, description="0: until stopped")]


class PositionData(BaseModel):
    """A taught position's values: the one check of a position (teach, edit, import)."""

    model_config = ConfigDict(extra="forbid", strict=True)
    name: Name
    joints: Joints
    gripper: Angle | None = None


class ProgramData(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    name: Name
    loops: Loops = 1


def _validated(model: type[BaseModel], where: str, **values: Any) -> BaseModel:
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        message, allowed = explain(exc, where, model, sep=".")
        raise Invalid(message, allowed) from None


def clean_name(name: Any, where: str = "") -> str:
    """A position or program name, trimmed; the error names ``where``'s ``name`` (or, when
    ``where`` ends in another field, that field)."""
    _head, dot, last = where.rpartition(".")
    if dot and not last.startswith("name"):
        try:
            return _validated(ProgramData, "", name=name).name
        except Invalid as exc:
            raise Invalid(f"{where}{exc.message.removeprefix('name')}", exc.allowed) from None
    return _validated(ProgramData, where, name=name).name


def clean_joints(joints: Any, what: str = "") -> list[float]:
    data = _validated(PositionData, what, name="x", joints=_floats(joints))
    return [float(v) for v in data.joints]


def clean_gripper(gripper: Any, what: str = "") -> float | None:
    data = _validated(PositionData, what, name="x", joints=[0.0] * N_JOINTS, gripper=gripper)
    return None if data.gripper is None else float(data.gripper)


def clean_position(name: Any, joints: Any, gripper: Any, where: str = "") -> PositionData:
    """All of a position at once (an import row): name, joints and gripper."""
    return _validated(PositionData, where, name=name, joints=_floats(joints), gripper=gripper)


def clean_loops(loops: Any) -> int:
    try:
        return ProgramData.model_validate({"name": "x", "loops": loops}).loops
    except ValidationError:
        raise Invalid(
            f"loops must be an integer 0..{LOOPS_MAX} (0 = until stopped), got {loops!r}",
            {"loops": [0, LOOPS_MAX]},
        ) from None


def clean_step(step: Step | Any, where: str) -> Step:
    """A step model as is (the API validated it), or a dict checked by its type's model."""
    if isinstance(step, Step):
        return step
    try:
        return parse_step(step, where)
    except StepInvalid as exc:
        raise Invalid(exc.message, exc.allowed) from None


def _floats(joints: Any) -> Any:
    """Joints as stored: a tuple is a list too (the model is strict about the container)."""
    return list(joints) if isinstance(joints, tuple) else joints


def known_id(value: Any) -> bool:
    """An id SQLite can look up (a bigger int would overflow: it cannot exist anyway)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= ID_MAX


@dataclass
class Position:
    id: int
    name: str
    joints: list[float]
    gripper: float | None
    order: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class StoredSteps(Sequence[Step]):
    """A stored program's steps as their rows (type, JSON), each parsed when it is read.

    A program can have 100,000 steps. Built all at once, their objects set off full garbage
    collections of 100-200 ms (a collection holds the GIL: the event loop and the E-stop
    wait), at every start of a run and every read of the program. The rows are two strings
    each, which the collector leaves alone; a run parses one step at a time.
    """

    __slots__ = ("_last", "_rows")

    def __init__(self, rows: list[tuple[str, str]]) -> None:
        self._rows = rows
        self._last: tuple[int, Step] | None = None  # a run reads its step more than once

    def __len__(self) -> int:
        return len(self._rows)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [step_from_row(*row) for row in self._rows[i]]
        i = range(len(self._rows))[i]  # negative indexes, IndexError past the end
        last = self._last
        if last is not None and last[0] == i:
            return last[1]
        step = step_from_row(*self._rows[i])
        self._last = (i, step)
        return step

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Sequence) and not isinstance(other, str):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"StoredSteps({len(self)} steps)"


@dataclass
class Program:
    id: int
    name: str
    loops: int
    steps: Sequence[Step] = field(default_factory=list)  # StoredSteps when read from a store

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "loops": self.loops,
            "steps": [s.to_dict() for s in self.steps],
        }
