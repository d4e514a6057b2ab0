"""The exported replay script is valid Python for any program name and carries the joints."""

from __future__ import annotations

import ast
import sys

import pytest

from app.server.script_export import program_script
from app.server.store import Position, Program, Step
from kinematics import default_robot

NAMES = ["pick", 'a"""b', "tab\tand\\slash", "{braces} %s", "ünïcode ☃", "x" * 64, "it's"]


@pytest.mark.parametrize("name", NAMES)
def test_script_compiles_for_any_name(name):
    positions = {1: Position(1, name, [1.5, -2.0, 3.25, 0.0, 10.0], 30.0, 1)}
    prog = Program(
        7,
        name,
        2,
        [
            Step.from_dict({"type": "move", "position_id": 1, "speed_percent": 40}),
            Step.from_dict({"type": "gripper", "action": "close"}),
            Step.from_dict({"type": "wait", "seconds": 0.5}),
            Step.from_dict({"type": "gripper", "angle": 22.5}),
            Step.from_dict({"type": "move", "position_id": 1, "kind": "linear"}),
        ],
    )
    text = program_script(prog, positions, base_url="http://127.0.0.1:9", robot=default_robot())
    tree = ast.parse(text)
    calls = [ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Call)]
    assert "arm.move_joints([1.5, -2, 3.25, 0, 10], speed_percent=40)" in calls
    assert "arm.gripper(action='close')" in calls
    assert "arm.gripper(angle=22.5)" in calls
    assert "time.sleep(0.5)" in calls
    assert any(c.startswith("arm.move_linear([") for c in calls)
    assert "default=2" in text and "'http://127.0.0.1:9'" in text
    name = text.split('default="script-', 1)[1].split('"', 1)[0]
    assert 1 <= len(name) <= 64 and name.isascii()
    assert '"X-Client-Id": "py-" + secrets.token_hex' in text  # never a fixed id
    imports = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imports |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert all(m.split(".")[0] in sys.stdlib_module_names for m in imports), imports


def test_empty_program_script_is_valid():
    text = program_script(Program(1, "empty", 0, []), {})
    ast.parse(text)
    assert "until stopped" in text
