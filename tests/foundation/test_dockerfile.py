"""Docker cannot run on the build machines, so check the Dockerfile as far as we can here:
every instruction is a real Dockerfile instruction, every COPY source exists in the repo, the
image runs as a non-root user, serves the pendant on the simulated arm and health-checks it."""

from __future__ import annotations

import json
import shlex

from tests.conftest import REPO

INSTRUCTIONS = {
    "FROM",
    "RUN",
    "CMD",
    "LABEL",
    "EXPOSE",
    "ENV",
    "ADD",
    "COPY",
    "ENTRYPOINT",
    "VOLUME",
    "USER",
    "WORKDIR",
    "ARG",
    "ONBUILD",
    "STOPSIGNAL",
    "HEALTHCHECK",
    "SHELL",
}


def parse_dockerfile(text: str) -> list[tuple[str, str]]:
    """(instruction, arguments) pairs, with line continuations joined and comments dropped."""
    out: list[tuple[str, str]] = []
    pending = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line = pending + line
        pending = ""
        word, _, rest = line.partition(" ")
        out.append((word, rest.strip()))
    assert not pending, "Dockerfile ends inside a line continuation"
    return out


def _dockerfile() -> list[tuple[str, str]]:
    return parse_dockerfile((REPO / "Dockerfile").read_text())


def test_every_instruction_is_known_and_uppercase():
    steps = _dockerfile()
    assert steps[0][0] == "FROM"
    for word, _ in steps:
        assert word in INSTRUCTIONS, f"unknown Dockerfile instruction {word!r}"


def test_base_image_is_python_311_slim():
    assert _dockerfile()[0][1].startswith("python:3.11-slim")


def test_copy_sources_exist_in_repo():
    copies = [args for word, args in _dockerfile() if word == "COPY"]
    assert copies
    for args in copies:
        *sources, _dest = shlex.split(args)
        for src in sources:
            assert (REPO / src).exists(), f"COPY source {src} is not in the repo"
    copied = {s for a in copies for s in shlex.split(a)[:-1]}
    for needed in ("pyproject.toml", "app", "kinematics", "static"):
        assert needed in copied, f"the image must contain {needed}"


def test_runs_as_non_root_user_created_in_image():
    steps = _dockerfile()
    users = [args for word, args in steps if word == "USER"]
    assert users and users[-1] not in {"root", "0"}
    runs = " ".join(args for word, args in steps if word == "RUN")
    assert "useradd" in runs and users[-1] in runs
    assert "dialout" in runs, "serial devices passed with --device belong to group dialout"


def test_cmd_serves_the_simulated_arm_on_the_exposed_port():
    steps = _dockerfile()
    cmd = json.loads(next(args for word, args in steps if word == "CMD"))
    assert cmd[:2] == ["armpendant", "serve"]
    assert cmd[cmd.index("--serial") + 1] == "sim"
    port = cmd[cmd.index("--port") + 1]
    exposed = {p for word, args in steps if word == "EXPOSE" for p in args.split()}
    assert port in exposed
    health = next(args for word, args in steps if word == "HEALTHCHECK")
    assert f"127.0.0.1:{port}/healthz" in health


def test_cli_accepts_the_image_command():
    """The CMD's flags must be flags `armpendant serve` really has."""
    from app.cli import build_parser

    steps = _dockerfile()
    cmd = json.loads(next(args for word, args in steps if word == "CMD"))
    args = build_parser().parse_args(cmd[1:])
    assert args.command == "serve"
