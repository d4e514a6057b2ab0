#!/usr/bin/env python3
"""Teach three positions, build a pick-and-place program from them, replay it, and print it
as a script. Start a server first (``armpendant serve``), then:

    python examples/teach_and_replay.py --url http://127.0.0.1:8000 [--token TOKEN]

Re-running it replaces what it taught before (same names), so it is safe to repeat.
"""

from __future__ import annotations

import argparse
import sys

from app.client import PendantClient, PendantError

POSES = {  # name: (joints in degrees, gripper)
    "example above": ([0.0, 10.0, 20.0, 0.0, 0.0], None),
    "example pick": ([0.0, 20.0, 30.0, -10.0, 0.0], None),
    "example place": ([30.0, 15.0, 25.0, 0.0, 0.0], None),
}
PROGRAM = "example pick and place"


def ensure_ready(arm: PendantClient) -> None:
    """Take control; confirm the power-up pose if the server asks for it."""
    arm.control("takeover")
    state = arm.state()
    if state["estop"]:
        arm.reset()
    if not arm.state()["confirmed"]:
        arm.confirm()


def teach(arm: PendantClient) -> dict[str, int]:
    ids = {}
    for name, (joints, gripper) in POSES.items():
        existing = arm.find_position(name)
        if existing:
            ids[name] = arm.update_position(existing["id"], joints=joints, gripper=gripper)["id"]
        else:
            ids[name] = arm.teach(name, joints=joints, gripper=gripper)["id"]
    return ids


def build_program(arm: PendantClient, ids: dict[str, int], loops: int, approach: str) -> dict:
    """Pick and place; ``approach`` ("linear" or "joint") is how it goes down and up."""

    def move(name: str, kind: str = "joint", speed: float = 100) -> dict:
        return {"type": "move", "position_id": ids[name], "kind": kind, "speed_percent": speed}

    steps = [
        move("example above"),
        {"type": "gripper", "action": "open"},
        move("example pick", approach, 60),
        {"type": "gripper", "action": "close"},
        {"type": "wait", "seconds": 0.2},
        move("example above", approach, 60),
        move("example place"),
        {"type": "gripper", "action": "open"},
    ]
    existing = arm.find_program(PROGRAM)
    if existing:
        return arm.replace_program(existing["id"], PROGRAM, steps, loops)
    return arm.create_program(PROGRAM, steps, loops)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="http://127.0.0.1:8000")
    parser.add_argument("--token", default=None)
    parser.add_argument("--loops", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("--print-script", action="store_true")
    parser.add_argument(
        "--approach",
        choices=("linear", "joint"),
        default="linear",
        help="straight-line (needs IK) or joint moves down to the part",
    )
    args = parser.parse_args(argv)
    with PendantClient(args.url, name="example", token=args.token) as arm:
        try:
            ensure_ready(arm)
            ids = teach(arm)
            program = build_program(arm, ids, args.loops, args.approach)
            print(
                f"program {program['name']!r}: {len(program['steps'])} steps, "
                f"{program['loops']} loop(s)"
            )
            arm.run_program(program["id"])
            result = arm.wait_program_done(args.timeout)
        except PendantError as exc:
            print(f"refused: {exc.code}: {exc.message}", file=sys.stderr)
            return 1
        print(
            f"result: {result['result']}"
            + (f" ({result['message']})" if result.get("message") else "")
        )
        final = arm.state()
        print("arm at", final["joints"], "gripper", final["gripper"])
        if args.print_script:
            print(arm.script(program["id"]))
    return 0 if result["result"] == "done" else 1


if __name__ == "__main__":
    sys.exit(main())
