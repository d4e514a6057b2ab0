"""The firmware's protocol, motion and settings code on the host under ASan + UBSan (doctest).

One pytest case per doctest TEST_CASE, so the suite's summary counts them; the names are read
from the sources at collection, and a guard checks the binary runs exactly those cases.
"""

from __future__ import annotations

import re
import subprocess

import pytest

from tests.conftest import require_tool
from tests.support.emulator import BUILD, FIRMWARE, make

HOST_BIN = BUILD / "host" / "unit_tests"
_CASE = re.compile(r'^TEST_CASE\("((?:[^"\\]|\\.)*)"\)', re.M)


def _case_names() -> list[str]:
    names = []
    for src in sorted((FIRMWARE / "host").glob("*.cpp")):
        names += _CASE.findall(src.read_text())
    return names


CASES = _case_names()


@pytest.fixture(scope="module")
def unit_tests():
    require_tool("g++", "make", "/usr/include/doctest/doctest.h")
    make("build/host/unit_tests")
    return HOST_BIN


def _filter(name: str) -> str:
    # doctest filters treat ',' as a separator and '*'/'?' as wildcards
    return re.sub(r"[,*?\[\]\\]", "?", name)


def test_every_case_is_collected(unit_tests):
    r = subprocess.run([str(unit_tests), "--count"], capture_output=True, text=True, timeout=60)
    m = re.search(r"unskipped test cases passing the current filters: (\d+)", r.stdout)
    assert m, r.stdout
    assert int(m.group(1)) == len(CASES) > 40


@pytest.mark.parametrize("name", CASES)
def test_doctest_case(unit_tests, name):
    r = subprocess.run(
        [str(unit_tests), f"--test-case={_filter(name)}", "--no-version"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, f"{name}\n{r.stdout}\n{r.stderr}"
    assert re.search(r"test cases:\s+1 \|\s+1 passed", r.stdout), r.stdout
