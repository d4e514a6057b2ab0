"""A program as a short stand-alone Python script that replays it through the REST API.

The script carries the joint values of every position it visits, so it still replays the
same motion after the positions are edited or deleted on the server.
"""

from __future__ import annotations

from typing import Any

from app.server.programs import linear_target
from app.server.store import Position, Program, Step

_HEADER = '''#!/usr/bin/env python3
"""Replays the armpendant program {name!r} ({n} steps, {loops_text}) through the REST API.

Exported from {base_url}. Usage: python {file} [--url URL] [--token TOKEN] [--loops N]
Needs the armpendant package (app.client) on the Python path.
"""

import argparse
import time

from app.client import PendantClient


def replay(arm: PendantClient) -> None:
'''

_FOOTER = """

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default={base_url!r})
    parser.add_argument("--token", default=None)
    parser.add_argument("--loops", type=int, default={loops}, help="0: until Ctrl-C")
    args = parser.parse_args()
    # a random client id (the holder's secret); others see the name
    with PendantClient(args.url, name="script-{ident}", token=args.token) as arm:
        loop = 0
        while args.loops == 0 or loop < args.loops:
            loop += 1
            print(f"loop {{loop}}", flush=True)
            replay(arm)


if __name__ == "__main__":
    main()
"""


def _num(value: float) -> str:
    return f"{float(value):.3f}".rstrip("0").rstrip(".") or "0"


def _vec(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _step_lines(step: Step, positions: dict[int, Position], robot: Any) -> list[str]:
    if step.type == "wait":
        return [f"time.sleep({_num(step.seconds)})"]
    if step.type == "gripper":
        call = (
            f"arm.gripper(action={step.action!r})"
            if step.action is not None
            else f"arm.gripper(angle={_num(step.angle)})"
        )
        return [call, "arm.wait_idle()"]
    pos = positions[step.position_id]
    speed = "" if step.speed_percent is None else f", speed_percent={_num(step.speed_percent)}"
    lines = [f"# position {pos.name!r}"]
    if step.kind == "linear" and robot is not None:
        xyz, pitch = linear_target(robot, pos.joints)
        lines += [f"arm.move_linear({_vec(xyz)}, pitch={_num(pitch)}{speed})", "arm.wait_idle()"]
    lines += [f"arm.move_joints({_vec(pos.joints)}{speed})", "arm.wait_idle()"]
    return lines


def script_ident(name: str) -> str:
    """ASCII letters, digits and ``_`` from a program name: a file name, an id, a header."""
    return "".join(c if c.isascii() and c.isalnum() else "_" for c in name)[:40] or "program"


def program_script(
    program: Program,
    positions: dict[int, Position],
    *,
    base_url: str = "http://127.0.0.1:8000",
    robot: Any = None,
) -> str:
    """The script text; ``positions`` maps id to Position for the program's move steps."""
    ident = script_ident(program.name)
    loops_text = "until stopped" if program.loops == 0 else f"{program.loops} loop(s)"
    body: list[str] = []
    for i, step in enumerate(program.steps):
        body.append(f"# step {i + 1}")
        body += _step_lines(step, positions, robot)
    if not body:
        body = ["pass"]
    safe_name = program.name.replace('"', "'")  # never closes the docstring
    text = _HEADER.format(
        name=safe_name,
        n=len(program.steps),
        loops_text=loops_text,
        base_url=base_url,
        file=f"{ident}.py",
    )
    text += "".join(f"    {line}\n" for line in body)
    text += _FOOTER.format(base_url=base_url, loops=program.loops, ident=ident)
    return text
