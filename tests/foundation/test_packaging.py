"""The wheel must carry everything an installed pendant needs: the page, the robot file, the CLI."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import pytest

from tests.conftest import REPO


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(REPO),
        ],
        check=True,
        timeout=300,
    )
    (path,) = out.glob("armpendant-*.whl")
    return zipfile.ZipFile(path)


def test_wheel_contains_page_robot_file_and_packages(wheel):
    names = set(wheel.namelist())
    assert "app/static/index.html" in names
    assert "kinematics/robots/thangs5.toml" in names
    assert "app/cli.py" in names and "kinematics/__init__.py" in names
    static_repo = {p.name for p in (REPO / "static").iterdir() if p.is_file()} - {"__init__.py"}
    static_whl = {n.split("/", 2)[2] for n in names if n.startswith("app/static/")}
    assert static_repo <= static_whl, f"missing from wheel: {static_repo - static_whl}"


def test_wheel_declares_console_script(wheel):
    entry = next(n for n in wheel.namelist() if n.endswith("entry_points.txt"))
    text = wheel.read(entry).decode()
    assert "armpendant = app.cli:main" in text


def test_static_dir_resolves_to_the_page():
    from app.paths import static_dir

    assert (static_dir() / "index.html").is_file()
