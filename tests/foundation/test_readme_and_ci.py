"""The README opens with the two commands a newcomer runs; .ci/run runs the second one."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

from tests.conftest import REPO


def first_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    block = re.search(r"```(?:bash|sh)?\n(.*?)```", text, re.S)
    assert block, "README must open with a code block of commands"
    before = text[: block.start()]
    assert before.count("\n## ") == 0, "the commands come before any section"
    lines = [ln.split("#")[0].strip() for ln in block.group(1).splitlines()]
    return [ln for ln in lines if ln]


def test_readme_opens_with_exactly_two_commands_that_exist():
    cmds = first_commands()
    assert len(cmds) == 2, cmds
    for cmd in cmds:
        script = cmd.split()[1]
        assert (REPO / script).is_file(), f"{script} named in README does not exist"


def test_ci_runs_the_readme_test_command():
    test_cmd = first_commands()[1]
    ci = (REPO / ".ci" / "run").read_text()
    assert test_cmd in ci


def test_missing_tool_fails_under_ci_and_skips_elsewhere(tmp_path):
    probe = tmp_path / "test_probe.py"
    probe.write_text(
        textwrap.dedent("""
        from tests.conftest import require_tool

        def test_needs_tool():
            require_tool("armpendant-no-such-tool-xyz")
    """)
    )

    def run(ci: str) -> subprocess.CompletedProcess:
        env = {**os.environ, "CI": ci, "PYTHONPATH": str(REPO)}
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                "--rootdir",
                str(tmp_path),
                str(probe),
            ],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )

    strict = run("true")
    assert strict.returncode == 1, strict.stdout
    assert "1 failed" in strict.stdout and "missing tool" in strict.stdout
    relaxed = run("")
    assert relaxed.returncode == 0, relaxed.stdout
    assert "1 skipped" in relaxed.stdout
