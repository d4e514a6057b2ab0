"""The mutation check runs in the test command: every fault tests/mutation_core.py injects
into the safety core is caught by the core's tests (issue 22)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_every_injected_fault_of_the_safety_core_is_caught():
    proc = subprocess.run(
        [sys.executable, "tests/mutation_core.py"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    caught, total = map(
        int, re.search(r"(\d+) of (\d+) injected faults caught", proc.stdout).groups()
    )
    assert caught == total >= 8, proc.stdout
    assert "SURVIVED" not in proc.stdout
