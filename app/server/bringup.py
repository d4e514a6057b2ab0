"""The bring-up wizard's state (issue 13 item 2): servo trims, captured travel limits and the
gripper's open and closed angles, kept in a robot-file overlay beside the data
(``robot_overlay.json``) and in the arm's EEPROM (``$T``, ``$L``), so a new board gets them
back at connect.

The overlay only ever narrows: a captured limit lies inside the robot file's. The server
enforces it as the robot's own: the controller's robot (and the compute pool's) is the robot
file's narrowed by the overlay (``narrowing``), so jogs hold at a captured limit, IK only
offers solutions inside it, moves, lines and steps aimed outside are refused, and
``GET /robot`` and the program plot show it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from .errors import Refusal

log = logging.getLogger("armpendant.bringup")

FILE = "robot_overlay.json"
TRIM_MAX_US = 200  # the firmware's range for $T
MIN_SPAN_DEG = 5.0  # a captured limit leaves at least this much travel
MIN_GRIP_SPAN_DEG = 5.0
SETTLE_S = 5.0  # longest wait for the arm to finish easing a trim in before the next setting
SETTLE_POLL_S = 0.05
_SET = re.compile(r"\[SET\|CH:(\d)\|MIN:(-?[\d.]+)\|MAX:(-?[\d.]+)\|TRIM:(-?\d+)\]")


@dataclass
class Overlay:
    trims_us: list[int] = field(default_factory=lambda: [0] * 6)
    limits: list[list[float] | None] = field(default_factory=lambda: [None] * 5)
    gripper_open: float | None = None
    gripper_closed: float | None = None

    def to_json(self) -> dict:
        return {
            "version": 1,
            "trims_us": self.trims_us,
            "limits": self.limits,
            "gripper": {"open": self.gripper_open, "closed": self.gripper_closed},
        }


def load(data_dir: Path, robot) -> Overlay:
    """The overlay in ``data_dir``; an unreadable file or a value out of range is left out
    (logged), never widening anything."""
    ov = Overlay()
    try:
        data = json.loads((data_dir / FILE).read_text())
    except FileNotFoundError:
        return ov
    except (OSError, ValueError) as exc:
        log.warning("%s unreadable, ignored: %r", FILE, exc)
        return ov
    with contextlib.suppress(TypeError, ValueError, KeyError, AttributeError):
        trims = [int(v) for v in data.get("trims_us", [])]
        if len(trims) == 6 and all(-TRIM_MAX_US <= t <= TRIM_MAX_US for t in trims):
            ov.trims_us = trims
    with contextlib.suppress(TypeError, ValueError, AttributeError):
        for i, (j, lim) in enumerate(zip(robot.joints, data.get("limits", []), strict=False)):
            if lim is None:
                continue
            lo, hi = float(lim[0]), float(lim[1])
            if j.min_deg <= lo and hi <= j.max_deg and hi - lo >= MIN_SPAN_DEG:
                ov.limits[i] = [lo, hi]
    g = robot.gripper
    grip = data.get("gripper") or {}
    with contextlib.suppress(TypeError, ValueError, AttributeError):
        for key in ("open", "closed"):
            v = grip.get(key)
            if v is not None and g.min_deg <= float(v) <= g.max_deg:
                setattr(ov, f"gripper_{key}", float(v))
    return ov


def save(data_dir: Path, ov: Overlay) -> None:
    """Atomically: a crash mid-write leaves the old file, never half a file."""
    tmp = data_dir / (FILE + ".tmp")
    tmp.write_text(json.dumps(ov.to_json(), indent=1))
    os.replace(tmp, data_dir / FILE)


class BringUp:
    """The wizard's server side. ``ctl`` is the MotionController (its link, core and checks)."""

    def __init__(self, ctl, data_dir: Path) -> None:
        # self.robot: the robot file's, unnarrowed (what a capture may not go past)
        self.ctl, self.robot, self.data_dir = ctl, ctl.robot, data_dir
        self.overlay = load(data_dir, self.robot)
        self.channel: int | None = None  # the channel being trimmed: the 3D view shows the ghost
        self._lock = asyncio.Lock()  # one change at a time (file and arm agree)
        self._tasks: set[asyncio.Task] = set()
        self._apply_waits = False  # the reconnect's settings wait for a confirm
        self._enforce()

    def narrowing(self) -> tuple:
        """What the overlay changes in the robot (see ``narrow``); hashable, so the compute
        pool's processes can cache the robot it makes."""
        ov = self.overlay
        limits = tuple(tuple(lim) if lim else None for lim in ov.limits)
        return (limits, ov.gripper_open, ov.gripper_closed)

    def _enforce(self) -> None:
        """The controller's robot becomes the robot file's narrowed by the overlay."""
        self.ctl.use_robot(narrow(self.robot, self.narrowing()))

    # --- what others read ----------------------------------------------------------------

    def limits(self) -> list[tuple[float, float]]:
        """The joint limits the server enforces: the robot file's, narrowed by the overlay."""
        return [(j.min_deg, j.max_deg) for j in self.ctl.robot.joints]

    def gripper_angle(self, action: str) -> float:
        g = self.ctl.robot.gripper  # the enforced robot: the captured angles, else the file's
        return g.open_deg if action == "open" else g.closed_deg

    def reference(self) -> tuple[list[float], float]:
        """The pose a servo is trimmed at: the robot file's home, the gripper at its home."""
        return [float(v) for v in self.robot.home], float(self.robot.gripper.home_deg)

    def ghost(self) -> dict | None:
        """For the state stream: the channel being trimmed and the reference pose the 3D view
        draws as a ghost (None when no trim is under way)."""
        if self.channel is None:
            return None
        q, grip = self.reference()
        return {"channel": self.channel, "reference": q, "reference_gripper": grip}

    def state(self) -> dict:
        g = self.robot.gripper
        q, grip = self.reference()
        return {
            "channel": self.channel,
            "reference": q if self.channel is not None else None,
            "reference_gripper": grip if self.channel is not None else None,
            "trims_us": list(self.overlay.trims_us),
            "trim_range_us": [-TRIM_MAX_US, TRIM_MAX_US],
            "limits": [list(v) for v in self.limits()],
            "captured": [lim is not None for lim in self.overlay.limits],
            "robot_limits": [[j.min_deg, j.max_deg] for j in self.robot.joints],
            "gripper": {
                "open": self.gripper_angle("open"),
                "closed": self.gripper_angle("close"),
                "range": [g.min_deg, g.max_deg],
            },
        }

    # --- changes -------------------------------------------------------------------------

    def _check(self, client_id: str, what: str) -> None:
        """Early: only the client in control, only while nothing moves and the pose is
        confirmed. The safety core decides again when the line goes out (``_arm``)."""
        self.ctl.check_setting(client_id, what)

    async def begin(self, channel: int, client_id: str) -> dict:
        """Start trimming ``channel``: the arm moves to the reference pose, the 3D view shows
        it as a ghost."""
        _channel(channel)
        self.ctl.check_motion(client_id, what="trimming a servo")
        q, grip = self.reference()
        result = await self.ctl.move_joints(q, gripper=grip, client_id=client_id)
        self.channel = channel
        return {"channel": channel, "move": result}

    def finish(self) -> None:
        self.channel = None

    async def set_trim(
        self, channel: int, *, us: int | None, step: int | None, client_id: str
    ) -> dict:
        i = _channel(channel) - 1
        if (us is None) == (step is None):
            raise Refusal(
                "validation",
                "give either us (the trim) or step (a nudge), not both",
                {"us": [-TRIM_MAX_US, TRIM_MAX_US], "step": [-50, 50]},
                status=422,
            )
        self._check(client_id, "changing a trim")
        async with self._lock:
            want = us if us is not None else self.overlay.trims_us[i] + int(step or 0)
            if not -TRIM_MAX_US <= want <= TRIM_MAX_US:
                raise Refusal(
                    "validation",
                    f"trim {want} us of channel {channel} is outside -{TRIM_MAX_US}..{TRIM_MAX_US}"
                    " us: a horn further off than that needs remounting one spline over",
                    {"us": [-TRIM_MAX_US, TRIM_MAX_US], "now": self.overlay.trims_us[i]},
                    status=422,
                )
            await self._arm(f"$T {channel} {want}", client_id)
            self.overlay.trims_us[i] = want
            await asyncio.to_thread(save, self.data_dir, self.overlay)
        return {"channel": channel, "trim_us": want}

    async def capture_limit(self, joint: int, end: str, client_id: str) -> dict:
        """The joint's current angle becomes its ``end`` limit (the user jogged to the stop
        and stepped back a margin); never past the robot file's limit."""
        i = _joint(joint) - 1
        self._check(client_id, "capturing a limit")
        async with self._lock:
            j = self.robot.joints[i]
            lo, hi = self.limits()[i]
            v = round(float(self.ctl.setpoint[i]), 1)
            if end == "min":
                lo = max(j.min_deg, v)
            else:
                hi = min(j.max_deg, v)
            if hi - lo < MIN_SPAN_DEG:
                raise Refusal(
                    "validation",
                    f"joint {joint} ({j.name}): {lo:.1f}..{hi:.1f} leaves under "
                    f"{MIN_SPAN_DEG:g} deg of travel; jog to the other side first, or reset "
                    "its limits",
                    {"min": j.min_deg, "max": j.max_deg, "joint_now": v},
                    status=422,
                )
            await self._arm(f"$L {joint} {lo:g} {hi:g}", client_id)
            self.overlay.limits[i] = [lo, hi]
            self._enforce()
            await asyncio.to_thread(save, self.data_dir, self.overlay)
        return {"joint": joint, "limits": [lo, hi]}

    async def reset_limit(self, joint: int, client_id: str) -> dict:
        i = _joint(joint) - 1
        self._check(client_id, "resetting a limit")
        async with self._lock:
            j = self.robot.joints[i]
            await self._arm(f"$L {joint} {j.min_deg:g} {j.max_deg:g}", client_id)
            self.overlay.limits[i] = None
            self._enforce()
            await asyncio.to_thread(save, self.data_dir, self.overlay)
        return {"joint": joint, "limits": [j.min_deg, j.max_deg]}

    async def capture_gripper(self, which: str, client_id: str) -> dict:
        self._check(client_id, "capturing the gripper")
        now, going = float(self.ctl.gripper), self.ctl.target[1]
        if abs(now - going) > 0.2:
            raise Refusal(
                "busy",
                f"the gripper is still moving (at {now:.1f}, going to "
                f"{going:.1f}): capture it once it is there",
                {"actions": ["wait"]},
            )
        async with self._lock:
            v = round(float(self.ctl.gripper), 1)
            other = self.gripper_angle("close" if which == "open" else "open")
            if abs(v - other) < MIN_GRIP_SPAN_DEG:
                raise Refusal(
                    "validation",
                    f"gripper {which} {v:g} is within {MIN_GRIP_SPAN_DEG:g} deg of its other "
                    f"end ({other:g}): drive the gripper to where it is {which} first",
                    {"range": [self.robot.gripper.min_deg, self.robot.gripper.max_deg]},
                    status=422,
                )
            setattr(self.overlay, f"gripper_{which}", v)
            self._enforce()
            await asyncio.to_thread(save, self.data_dir, self.overlay)
        return {which: v}

    async def _arm(self, line: str, client_id: str | None) -> None:
        """The line goes to the arm only if the safety core allows it when it is sent. The
        firmware refuses a setting while the previous trim still eases in (``error:12``, a
        fraction of a second): then it is sent again, the core deciding each time, until the
        arm takes it or ``SETTLE_S`` has passed. Only the arm's busy is waited out; the core's
        own refusals (moving, latched, not in control) are answered at once."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + SETTLE_S
        while True:
            try:
                await self.ctl.setting(line, client_id)
                return
            except Refusal as exc:
                if exc.code != "arm_busy" or loop.time() >= deadline:
                    raise
            await asyncio.sleep(SETTLE_POLL_S)

    # --- a (new) board at connect ----------------------------------------------------------

    async def apply_to_arm(self) -> int:
        """Give the arm the overlay's trims and limits where its EEPROM differs (a new or
        reflashed board); returns how many commands were sent. Each goes through the safety
        core as the server's own setting (refused while anything moves, latched, or powered
        at an unconfirmed pose)."""
        async with self._lock:
            lines = await self.ctl.settings_query(None)
            have: dict[int, tuple[float, float, int]] = {}
            for line in lines:
                m = _SET.search(line)
                if m:
                    have[int(m[1])] = (float(m[2]), float(m[3]), int(m[4]))
            sent = 0
            for ch, trim in enumerate(self.overlay.trims_us, start=1):
                if ch in have and have[ch][2] != trim:
                    await self._arm(f"$T {ch} {trim}", None)
                    sent += 1
            for joint, (lo, hi) in enumerate(self.limits(), start=1):
                if joint in have and (
                    abs(have[joint][0] - lo) > 0.05 or abs(have[joint][1] - hi) > 0.05
                ):
                    await self._arm(f"$L {joint} {lo:g} {hi:g}", None)
                    sent += 1
            return sent

    def link_up(self) -> None:
        """Called by the controller on every (re)connect."""

        async def run() -> None:
            try:
                n = await self.apply_to_arm()
                self._apply_waits = False
                if n:
                    self.ctl.announce(
                        "trims_applied",
                        f"the arm got its saved trims and limits back ({n} settings)",
                    )
            except Refusal as exc:  # latched, or powered unconfirmed: after the confirm
                self._apply_waits = True
                log.warning("the saved trims and limits wait: %s", exc.message)
            except Exception as exc:  # the link may have dropped again: next connect retries
                log.warning("applying the overlay to the arm failed: %r", exc)

        task = asyncio.get_running_loop().create_task(run())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def confirmed(self) -> None:
        """Called by the controller after a confirm: settings that waited for it go now."""
        if self._apply_waits:
            self.link_up()


def narrow(robot, narrowing: tuple):
    """``robot`` with a ``BringUp.narrowing()`` applied: (limits, gripper open, closed)."""
    limits, gripper_open, gripper_closed = narrowing
    return robot.with_limits(limits, gripper_open=gripper_open, gripper_closed=gripper_closed)


def _in_range(value: int, top: int, what: str, key: str) -> int:
    """``value`` when it is 1..``top``, else a 422 saying what the numbers mean."""
    if not 1 <= value <= top:
        raise Refusal(
            "validation", f"{key} {value}: {what}", {key: [1, top]}, status=422
        )  # fmt: skip
    return value


def _channel(channel: int) -> int:
    return _in_range(channel, 6, "1..5 are the joints, 6 the gripper", "channel")


def _joint(joint: int) -> int:
    return _in_range(joint, 5, "limits are captured for joints 1..5", "joint")
