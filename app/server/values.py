"""Value types of the API's request bodies, defined once for motion and teach.

Strict (a JSON string ``"10"`` is not an angle: 422 naming the field), finite (no NaN or
infinity) and bounded, so nothing absurd reaches a plan, the store or the arm. The robot's
own limits (joint ranges, the gripper's range) are checked against the robot file by the
endpoints; these bounds hold whatever the robot file says.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, Strict

ANGLE_MAX_DEG = 360.0
LENGTH_MAX_MM = 1e5

Angle = Annotated[float, Strict(), Field(allow_inf_nan=False, ge=-ANGLE_MAX_DEG, le=ANGLE_MAX_DEG)]
Length = Annotated[float, Strict(), Field(allow_inf_nan=False, ge=-LENGTH_MAX_MM, le=LENGTH_MAX_MM)]
Joints = Annotated[list[Angle], Field(min_length=5, max_length=5)]
Vec3 = Annotated[list[Length], Field(min_length=3, max_length=3)]
Percent = Annotated[float, Strict(), Field(ge=1, le=100, allow_inf_nan=False)]

JogScale = Annotated[
    float,
    Strict(),
    Field(
        gt=0,
        le=1,
        allow_inf_nan=False,
        description="0..1 of the jog speed (a gamepad stick's push); default 1",
    ),
]

PATH_MAX_SAMPLES = 30_000  # 10 minutes of a 50 Hz recording
PATH_MAX_S = 3600.0
PathTimes = Annotated[
    list[Annotated[float, Strict(), Field(ge=0, le=PATH_MAX_S, allow_inf_nan=False)]],
    Field(min_length=2, max_length=PATH_MAX_SAMPLES, description="seconds from the first sample"),
]
PathJoints = Annotated[
    list[Joints],
    Field(min_length=2, max_length=PATH_MAX_SAMPLES, description="5 joint angles per sample"),
]
PathPercent = Annotated[
    float,
    Strict(),
    Field(ge=25, le=200, allow_inf_nan=False, description="% of the recorded speed, 25..200"),
]
