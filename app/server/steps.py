"""The program step types, one class each: the only place a step type is defined.

A step class declares, in one place:

- its schema: the pydantic fields (the API's request body, the store's check of a saved or
  imported step, the OpenAPI schema: one validation for all three);
- ``check(robot)``: what depends on the robot file (e.g. the gripper's range);
- ``run(ctx)``: what the program runner does for it (``ctx`` is a ``RunContext``);
- ``script(ctx)``: its lines in the exported stand-alone Python script (``ScriptContext``),
  and ``SCRIPT_METHODS``: the methods of the script's small client those lines call;
- ``preview(n, positions)``: where it takes the arm, for the 3D path preview;
- ``timeline(tl, n)``: what it adds to the planned motion against time, for the program plot
  (``tl`` is a ``timeline.Timeline``);
- ``position_ids()``: the taught positions it uses (the store keeps those from deletion).

Its form in the page is in ``static/steps.js`` under the same ``type``. A new step type is a new
class here (added to ``STEP_CLASSES``) and a new entry there; nothing else changes: the store,
the timeline, the script export and the runner ask the class (``register`` adds one at run
time, as tests/server/test_step_registry.py does with a toy type).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Annotated, Any, ClassVar, Literal, Protocol, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from app.server.values import Angle, PathJoints, PathPercent, PathTimes, Percent

ID_MAX = 2**53  # ids are JSON numbers: keep them exact in JavaScript too
WAIT_MAX_S = 3600.0

Id = Annotated[int, Field(ge=0, le=ID_MAX)]


class StepInvalid(ValueError):
    """A step that does not fit its schema or the robot; ``allowed`` as the API carries it."""

    def __init__(self, message: str, allowed: Any = None, code: str = "validation") -> None:
        super().__init__(message)
        self.message, self.allowed, self.code = message, allowed, code


@dataclass(frozen=True)
class PathTarget:
    """Where a step takes the arm, for the path preview: a joint or a straight-line move."""

    kind: str  # "joint" | "linear"
    joints: tuple[float, ...]
    label: str


class RunContext(Protocol):
    """What the program runner gives a step to run with (see ``programs.py``)."""

    controller: Any
    client_id: str
    robot: Any
    positions: dict[int, Any]  # id -> Position, the ones the program uses, read at start

    async def wait(self, seconds: float) -> None: ...  # wakes at once for pause/stop
    async def wait_idle(self) -> None: ...  # until the move ends; raises on E-stop/timeout
    async def wait_gripper(self, angle: float) -> None: ...  # until the gripper is there
    def interrupted(self) -> bool: ...  # paused or stopped meanwhile


@dataclass
class ScriptContext:
    """What a step's script lines may use: the positions (joints are copied into the script,
    so it replays the same motion after the positions change) and the robot (TCP targets)."""

    positions: dict[int, Any]
    robot: Any = None


def _num(value: float) -> str:
    return f"{float(value):.3f}".rstrip("0").rstrip(".") or "0"


def _vec(values: Sequence[float]) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


class Step(BaseModel):
    """The common part of every step type (its ``type`` tag) and the hooks' defaults."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    type: str

    # methods of the exported script's ``Arm`` client that ``script`` lines call (source,
    # indented as methods; ``self.call(method, path, body)`` is the REST call): each step
    # type brings its own, the script carries those of every registered type
    SCRIPT_METHODS: ClassVar[str] = ""

    def to_dict(self) -> dict[str, Any]:
        """The API and storage shape: the fields that are set."""
        return self.model_dump(exclude_none=True)

    @classmethod
    def from_dict(cls, data: Any, where: str = "step") -> Step:
        """Check one step dict against its type's schema; raises ``StepInvalid``."""
        return parse_step(data, where)

    def position_ids(self) -> tuple[int, ...]:
        return ()

    def check(self, robot: Any) -> None:
        """What the schema cannot know: the robot file's limits. Raises ``StepInvalid``."""

    async def run(self, ctx: RunContext) -> None:
        raise NotImplementedError

    def script(self, ctx: ScriptContext) -> list[str]:
        raise NotImplementedError

    def preview(self, n: int, positions: dict[int, Any]) -> list[PathTarget | str]:
        """Path targets (or problem texts) of step ``n`` (from 1); most steps do not move."""
        return []

    def timeline(self, tl: Any, n: int) -> None:
        """Add this step's planned motion to ``tl`` (a ``timeline.Timeline``); most steps
        take no time."""


class MoveStep(Step):
    """Move to a taught position, in joint space or on a straight TCP line."""

    type: Literal["move"]
    position_id: Id
    kind: Literal["joint", "linear"] = "joint"
    speed_percent: Percent | None = Field(None, description="default: the speed override")

    def position_ids(self) -> tuple[int, ...]:
        return (self.position_id,)

    async def run(self, ctx: RunContext) -> None:
        # a program move does not apply the position's stored gripper angle: the program's
        # gripper steps decide the gripper, so a taught "open" never drops a gripped part
        ctl, pos = ctx.controller, ctx.positions[self.position_id]
        if self.kind == "linear":
            xyz, pitch = linear_target(ctx.robot, pos.joints)
            await ctl.move_linear(
                xyz, pitch=pitch, speed_percent=self.speed_percent, client_id=ctx.client_id
            )
            await ctx.wait_idle()
            if ctx.interrupted():
                return
        # (after a linear move this lands exactly on the taught joints, wrist roll too)
        await ctl.move_joints(
            list(pos.joints), speed_percent=self.speed_percent, client_id=ctx.client_id
        )
        await ctx.wait_idle()

    SCRIPT_METHODS: ClassVar[str] = """
    def move_joints(self, joints, speed_percent=None):
        body = self._body(kind="joint", joints=joints, speed_percent=speed_percent)
        return self.call("POST", "/move", body)

    def move_linear(self, position, pitch=None, speed_percent=None):
        body = self._body(kind="linear", position=position, pitch=pitch)
        return self.call("POST", "/move", dict(body, **self._body(speed_percent=speed_percent)))
"""

    def script(self, ctx: ScriptContext) -> list[str]:
        pos = ctx.positions[self.position_id]
        speed = "" if self.speed_percent is None else f", speed_percent={_num(self.speed_percent)}"
        lines = [f"# position {pos.name!r}"]
        if self.kind == "linear" and ctx.robot is not None:
            xyz, pitch = linear_target(ctx.robot, pos.joints)
            lines += [
                f"arm.move_linear({_vec(xyz)}, pitch={_num(pitch)}{speed})",
                "arm.wait_idle()",
            ]
        return [*lines, f"arm.move_joints({_vec(pos.joints)}{speed})", "arm.wait_idle()"]

    def preview(self, n: int, positions: dict[int, Any]) -> list[PathTarget | str]:
        pos = positions.get(self.position_id)
        if pos is None:
            return [f"step {n}: position #{self.position_id} no longer exists"]
        return [PathTarget(self.kind, tuple(pos.joints), f"step {n} ({pos.name})")]

    def timeline(self, tl: Any, n: int) -> None:
        pos = tl.positions.get(self.position_id)
        if pos is None:
            tl.refuse(f"position #{self.position_id} no longer exists")
            return
        if self.kind == "linear":  # as run(): the line, then the last bit in joint space
            xyz, pitch = linear_target(tl.robot, pos.joints)
            tl.linear_move(xyz, pitch, self.speed_percent)
            if tl.stopped:
                return
        tl.joint_move(list(pos.joints), self.speed_percent)


class GripperStep(Step):
    """Open or close the gripper, or set it to an angle."""

    type: Literal["gripper"]
    action: Literal["open", "close"] | None = None
    angle: Angle | None = Field(None, description="degrees, within the robot's gripper range")

    @model_validator(mode="after")
    def _one_of(self) -> GripperStep:
        if (self.action is None) == (self.angle is None):
            raise ValueError("a gripper step needs exactly one of action (open or close) or angle")
        return self

    def check(self, robot: Any) -> None:
        if robot is None or self.angle is None:
            return
        if bad := robot.gripper_violation(self.angle):
            g = robot.gripper
            raise StepInvalid(
                bad,
                {"gripper": [g.min_deg, g.max_deg]},
                code="joint_limit",
            )

    def target(self, robot: Any) -> float:
        if self.angle is not None:
            return self.angle
        return robot.gripper.open_deg if self.action == "open" else robot.gripper.closed_deg

    async def run(self, ctx: RunContext) -> None:
        # open / close: the angles captured in the bring-up wizard, as POST /gripper
        angle = self.angle if self.angle is not None else ctx.controller.gripper_angle(self.action)
        await ctx.controller.set_gripper(angle, ctx.client_id)
        await ctx.wait_gripper(angle)
        await ctx.wait_idle()

    def timeline(self, tl: Any, n: int) -> None:
        tl.gripper_to(self.target(tl.robot))

    SCRIPT_METHODS: ClassVar[str] = """
    def gripper(self, action=None, angle=None):
        return self.call("POST", "/gripper", self._body(action=action, angle=angle))
"""

    def script(self, ctx: ScriptContext) -> list[str]:
        if self.action is not None:
            return [f"arm.gripper(action={self.action!r})", "arm.wait_idle()"]
        return [f"arm.gripper(angle={_num(self.angle)})", "arm.wait_idle()"]


class WaitStep(Step):
    """Wait a number of seconds (a pause or stop wakes it at once)."""

    type: Literal["wait"]
    seconds: float = Field(ge=0, le=WAIT_MAX_S, allow_inf_nan=False)

    async def run(self, ctx: RunContext) -> None:
        await ctx.wait(self.seconds)

    def timeline(self, tl: Any, n: int) -> None:
        tl.hold(self.seconds)

    def script(self, ctx: ScriptContext) -> list[str]:
        return [f"time.sleep({_num(self.seconds)})"]


class SetSpeedStep(Step):
    """Set the speed override, as ``PUT /speed`` does (the same 1..100 % range, checked by the
    same type here and by the controller when it runs): the moves after it that have no
    ``speed_percent`` of their own run at it, for the rest of the run. It stays the arm's
    override after the run, as a change by hand does (the page's speed control shows it)."""

    type: Literal["set_speed"]
    percent: Percent = Field(description="the speed override, 1..100 %, as PUT /speed")

    async def run(self, ctx: RunContext) -> None:
        await ctx.controller.set_speed(self.percent, ctx.client_id)

    SCRIPT_METHODS: ClassVar[str] = """
    def set_speed(self, percent):
        return self.call("PUT", "/speed", {"percent": percent})
"""

    def timeline(self, tl: Any, n: int) -> None:
        tl.percent = float(self.percent)  # the override of the moves planned after it

    def script(self, ctx: ScriptContext) -> list[str]:
        return [f"arm.set_speed({_num(self.percent)})"]


class PathStep(Step):
    """Replay a joint path recorded while jogging, with its own timing, at ``speed_percent``
    of the recorded speed (the speed override does not scale it; slowed where a joint's speed
    or acceleration cap needs it). The arm first moves (in joint space) to the first sample."""

    type: Literal["path"]
    t: PathTimes
    joints: PathJoints
    speed_percent: PathPercent = 100.0

    PREVIEW_POINTS: ClassVar[int] = 48
    SCRIPT_METHODS: ClassVar[str] = """
    def move_path(self, t, joints, speed_percent=None):
        body = self._body(t=t, joints=joints, speed_percent=speed_percent)
        return self.call("POST", "/path", body)
"""

    @model_validator(mode="after")
    def _timed(self) -> PathStep:
        if len(self.t) != len(self.joints):
            raise ValueError(f"t has {len(self.t)} times but joints {len(self.joints)} samples")
        if self.t[0] != 0 or any(b <= a for a, b in zip(self.t, self.t[1:], strict=False)):
            raise ValueError("t starts at 0 and increases from sample to sample")
        return self

    @property
    def duration(self) -> float:
        return self.t[-1]

    def check(self, robot: Any) -> None:
        if robot is None:
            return
        from app.server.motion import limit_allowed, limit_violations

        for i, q in enumerate(self.joints):
            bad = limit_violations(robot, q)
            if bad:
                raise StepInvalid(
                    f"path sample {i}: {bad[0]}", limit_allowed(robot), code="joint_limit"
                )

    async def run(self, ctx: RunContext) -> None:
        ctl = ctx.controller
        await ctl.move_joints(list(self.joints[0]), client_id=ctx.client_id)
        await ctx.wait_idle()
        if ctx.interrupted():
            return
        await ctl.move_path(
            self.t, self.joints, speed_percent=self.speed_percent, client_id=ctx.client_id
        )
        await ctx.wait_idle()

    def script(self, ctx: ScriptContext) -> list[str]:
        t = "[" + ", ".join(_num(v) for v in self.t) + "]"
        q = "[" + ", ".join(_vec(row) for row in self.joints) + "]"
        return [
            f"# a recorded path: {len(self.t)} samples, {_num(self.duration)} s",
            f"path_t = {t}",
            f"path_joints = {q}",
            "arm.move_joints(path_joints[0])",
            "arm.wait_idle()",
            f"arm.move_path(path_t, path_joints, speed_percent={_num(self.speed_percent)})",
            "arm.wait_idle()",
        ]

    def preview(self, n: int, positions: dict[int, Any]) -> list[PathTarget | str]:
        stride = max(1, math.ceil(len(self.joints) / self.PREVIEW_POINTS))
        picks = [*self.joints[::stride], self.joints[-1]]
        return [PathTarget("joint", tuple(q), f"step {n} (path)") for q in picks]

    def timeline(self, tl: Any, n: int) -> None:
        tl.joint_move(list(self.joints[0]), None)
        if not tl.stopped:
            tl.path(self.t, self.joints, self.speed_percent)


STEP_CLASSES: tuple[type[Step], ...] = (MoveStep, GripperStep, WaitStep, SetSpeedStep, PathStep)

# --- the registry, built from STEP_CLASSES ---------------------------------------------------

# the REST body's type (its OpenAPI schema): the shipped types, fixed when the API is built
StepIn = Annotated[Union[STEP_CLASSES], Field(discriminator="type")]  # noqa: UP007
STEP_TYPES: dict[str, type[Step]] = {}
_ADAPTER: TypeAdapter[Step] = TypeAdapter(StepIn)


def _rebuild() -> None:
    global _ADAPTER
    classes = tuple(STEP_TYPES.values())
    _ADAPTER = TypeAdapter(Annotated[Union[classes], Field(discriminator="type")])  # noqa: UP007


def register(cls: type[Step]) -> type[Step]:
    """Add a step type: from now on it is parsed, checked, stored, planned and exported like
    the shipped ones (the REST body's schema keeps the shipped ``StepIn``)."""
    STEP_TYPES[_tag(cls)] = cls
    _rebuild()
    return cls


def unregister(cls: type[Step]) -> None:
    if STEP_TYPES.get(_tag(cls)) is cls:
        del STEP_TYPES[_tag(cls)]
        _rebuild()


def script_methods() -> str:
    """The client methods the script's step lines call: those of every registered type."""
    seen: list[str] = []
    for cls in STEP_TYPES.values():
        if cls.SCRIPT_METHODS and cls.SCRIPT_METHODS not in seen:
            seen.append(cls.SCRIPT_METHODS)
    return "".join(seen)


def parse_step(data: Any, where: str = "step") -> Step:
    """A step from its dict (API, import or stored shape); raises ``StepInvalid``."""
    if not isinstance(data, dict):
        raise StepInvalid(f"{where} must be an object with a type", {"type": list(STEP_TYPES)})
    kind = data.get("type")
    if kind not in STEP_TYPES:
        raise StepInvalid(
            f"{where}: type {kind!r} is not one of {', '.join(STEP_TYPES)}",
            {"type": list(STEP_TYPES)},
        )
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise StepInvalid(*explain(exc, where, STEP_TYPES[kind])) from None


def step_from_row(kind: str, params: str) -> Step:
    """A step as stored: its type column and its JSON. Rows written before the registry
    (schema v2, armpendant 0.x) carry every field of every type, unused ones null (and
    ``kind`` on all): those keep the type's own fields. (Parsed straight from the JSON: a
    program of 100,000 steps loads in about the time its JSON takes to parse.)"""
    cls = STEP_TYPES.get(kind)
    if cls is None:
        raise StepInvalid(f"stored step type {kind!r} is unknown")
    try:
        return cls.model_validate_json(params)
    except ValidationError:
        data = json.loads(params)
        return cls.model_validate(
            {k: v for k, v in data.items() if k in cls.model_fields and v is not None}
        )


def check_steps(steps: Sequence[Step], robot: Any, where: str = "steps.{i}") -> None:
    """Each step's robot check; the error names the step as ``where`` does (``{i}`` from 0)."""
    for i, step in enumerate(steps):
        try:
            step.check(robot)
        except StepInvalid as exc:
            raise StepInvalid(
                f"{where.format(i=i)}: {exc.message}", exc.allowed, exc.code
            ) from None


def explain(
    exc: ValidationError, where: str, model: type[BaseModel] | None = None, sep: str = ": "
) -> tuple[str, Any]:
    """The first error of a pydantic validation in words, and what is allowed: the field, what
    was wrong, the range (``step 2: speed_percent 0 is outside 1..100``, ``{"speed_percent":
    [1, 100]}``). ``sep`` joins ``where`` and the field (``positions[2].gripper``)."""
    err = exc.errors(include_url=False)[0]
    loc = [str(p) for p in err["loc"] if not (model and p == _tag(model))]
    field = ".".join(loc)
    at = (f"{where}{sep}{field}" if where else field) if field else where
    ctx = err.get("ctx") or {}
    value = err.get("input")
    kind = err["type"]
    if "allowed" in ctx:  # a custom error (e.g. a name) that says what is allowed
        return f"{at} {err['msg']}", ctx["allowed"]
    if kind in ("greater_than_equal", "less_than_equal", "greater_than", "less_than"):
        lo, hi = _bounds(model, loc[0] if loc else None)
        if lo is not None and hi is not None and isinstance(value, int | float):
            return f"{at} {value:g} is outside {lo:g}..{hi:g}", {loc[0]: [lo, hi]}
    if kind == "literal_error":
        allowed = str(ctx.get("expected", "")).replace("'", "")
        return f"{at} {value!r} is not {allowed}", {loc[0]: allowed.split(" or ")}
    if kind == "missing":
        return f"{at} is required", None
    if kind == "value_error":
        return f"{where}: {err['msg'].removeprefix('Value error, ')}", None
    if kind == "finite_number" or (isinstance(value, float) and not math.isfinite(value)):
        return f"{at} must be a finite number, got {value!r}", None
    return f"{at}: {err['msg']}", None


def _tag(model: type[BaseModel]) -> str | None:
    field = model.model_fields.get("type")
    return field.annotation.__args__[0] if field is not None else None


def _bounds(model: type[BaseModel] | None, name: str | None) -> tuple[Any, Any]:
    """A field's minimum and maximum as its JSON schema states them (optional fields too)."""
    if model is None or name is None:
        return None, None
    prop = _properties(model).get(name, {})
    for option in [prop, prop.get("items", {}), *prop.get("anyOf", ())]:
        if "minimum" in option or "maximum" in option:
            return option.get("minimum"), option.get("maximum")
    return None, None


STEP_TYPES.update((_tag(cls), cls) for cls in STEP_CLASSES)  # _ADAPTER: StepIn, as they are


@cache
def _properties(model: type[BaseModel]) -> dict[str, Any]:
    return model.model_json_schema().get("properties", {})


def linear_target(robot: Any, joints: Sequence[float]) -> tuple[list[float], float]:
    """TCP position and tool pitch (as move_linear's ``pitch`` means it) of a joint pose."""
    return [float(v) for v in robot.position(joints)], float(robot.tool_pitch(joints))
