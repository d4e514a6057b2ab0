"""Shared test helpers.

``require_tool`` is how a test says it needs an outside program (chromium, avr-gcc, simavr):
on a developer machine a missing tool skips the test; with ``CI=true`` it fails, so a missing
install step in the test command cannot hide behind a skip.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import settings

REPO = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
ARTIFACTS = REPO / "artifacts"


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in {"1", "true", "yes"}


# Property tests explore new random examples on a developer's machine (and keep what fails in
# .hypothesis/); under CI they draw the same examples every run, so a submission's result
# does not depend on the day's draw. A failure found locally becomes an @example.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("dev")
settings.load_profile("ci" if in_ci() else "dev")


def require_tool(*names: str) -> None:
    """Fail (under CI) or skip (elsewhere) unless every named program or file exists."""
    missing = [n for n in names if not (shutil.which(n) or Path(n).exists())]
    if not missing:
        return
    msg = f"missing tool(s): {', '.join(missing)}; `bash scripts/test.sh` installs them"
    if in_ci():
        pytest.fail(msg, pytrace=False)
    pytest.skip(msg)


@pytest.fixture(scope="session")
def artifacts_dir() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
