"""No dead code in app/ and kinematics/: vulture finds what nothing uses (the tests and the
benchmarks count as users); what it cannot see used is named in ``dead_code_allowed.py``."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO

ALLOWED = REPO / "tests/foundation/dead_code_allowed.py"
# used by frameworks, never by name: routes, validators, pydantic settings, ws commands
IGNORE_DECORATORS = "@router.*,@app.*,@model_validator,@field_validator,@pytest.*"
IGNORE_NAMES = "model_config,do_*,test_*,pytest_*"


def _vulture(*paths: str) -> list[str]:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vulture",
            *paths,
            "--min-confidence",
            "60",
            "--ignore-decorators",
            IGNORE_DECORATORS,
            "--ignore-names",
            IGNORE_NAMES,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert out.returncode in (0, 3), out.stderr  # 3: dead code found
    return out.stdout.splitlines()


def test_no_dead_code_in_the_product():
    found = _vulture("app", "kinematics", "tests", "benchmarks", str(ALLOWED))
    product = [line for line in found if line.startswith(("app/", "kinematics/"))]
    assert not product, (
        "unused code (remove it, or name it in tests/foundation/dead_code_allowed.py with "
        "who uses it):\n" + "\n".join(product)
    )


def test_the_rule_bites(tmp_path):
    """A function nothing calls is reported."""
    (tmp_path / "mod.py").write_text(
        "def used():\n    return 1\n\n\ndef unused():\n    return 2\n\n\nused()\n"
    )
    found = _vulture(str(tmp_path / "mod.py"))
    assert any("unused function 'unused'" in line for line in found), found
    assert not any("'used'" in line for line in found), found
