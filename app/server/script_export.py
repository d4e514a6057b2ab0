"""A program as a stand-alone Python script that replays it through the REST API.

The script needs nothing but ``python3`` (its standard library: urllib, json): it carries a
small client of its own, so it runs on any machine that reaches the server, without the
armpendant package or a venv. It carries the joint values of every position it visits, so it
still replays the same motion after the positions are edited or deleted on the server. Each
step's lines, and the client methods they call, come from its step type
(``app/server/steps.py``).
"""

from __future__ import annotations

from typing import Any

from app.server.steps import ScriptContext, script_methods
from app.server.store import Position, Program

_HEADER = '''#!/usr/bin/env python3
"""Replays the armpendant program {name} ({n} steps, {loops_text}) through the REST API.

Exported from {base_url}. Needs only Python 3.9+ (standard library):
    python3 {file} [--url URL] [--token TOKEN] [--loops N] [--name NAME]
It takes control of the arm (if nobody else holds it), and stops the arm on Ctrl-C.
"""

import argparse
import json
import secrets
import sys
import time
import urllib.error
import urllib.request

PROGRAM = {program!r}
'''

_CLIENT = '''

class Refused(Exception):
    """The server refused a request: its error code and message."""


class Arm:
    """The few REST calls a replay needs (docs/api.md)."""

    def __init__(self, url, token=None, name="script"):
        self.api = url.rstrip("/") + "/api/v1"
        # the client id is this client's secret: a random one; others see the name
        self.headers = {
            "X-Client-Id": "py-" + secrets.token_hex(16),
            "X-Client-Name": name,
            "Content-Type": "application/json",
        }
        if token:
            self.headers["Authorization"] = "Bearer " + token

    def call(self, method, path, body=None):
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(
            self.api + path, data=data, method=method, headers=self.headers
        )
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                return json.loads(response.read() or b"null")
        except urllib.error.HTTPError as exc:
            try:
                error = json.loads(exc.read())["error"]
            except (ValueError, KeyError, TypeError):
                error = {"code": "http_%d" % exc.code, "message": str(exc)}
            raise Refused("%s: %s" % (error.get("code"), error.get("message"))) from None

    @staticmethod
    def _body(**fields):
        return {k: v for k, v in fields.items() if v is not None}

    def stop(self):
        return self.call("POST", "/stop", {})

    def wait_idle(self, timeout=120.0, tol_deg=0.5):
        """Until the arm stands at its target; raises if the E-stop is pressed."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            s = self.call("GET", "/state")
            if s.get("estop"):
                raise Refused("estop_latched: " + (s.get("message") or "the E-stop is pressed"))
            pairs = list(zip(s.get("joints") or [], s.get("target") or []))
            if s.get("gripper") is not None and s.get("target_gripper") is not None:
                pairs.append((s["gripper"], s["target_gripper"]))
            if s.get("mode") not in ("moving", "jogging") and all(
                abs(a - b) <= tol_deg for a, b in pairs
            ):
                return s
            time.sleep(0.05)
        raise Refused("timeout: the arm did not reach its target in %g s" % timeout)
'''

_REPLAY = """

def replay(arm):
"""

_FOOTER = """

def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default={base_url!r})
    parser.add_argument("--token", default=None, help="the server's token, if it has one")
    parser.add_argument("--loops", type=int, default={loops}, help="0: until Ctrl-C")
    parser.add_argument("--name", default="script-{ident}", help="what others see")
    args = parser.parse_args()
    arm = Arm(args.url, args.token, args.name)
    try:
        arm.call("POST", "/control", {{"action": "acquire"}})
        loop = 0
        while args.loops == 0 or loop < args.loops:
            loop += 1
            print("%s: loop %d" % (PROGRAM, loop), flush=True)
            replay(arm)
    except Refused as exc:
        sys.exit("%s: refused: %s" % (PROGRAM, exc))
    except KeyboardInterrupt:
        arm.stop()
        sys.exit("%s: stopped" % PROGRAM)
    except OSError as exc:
        sys.exit("%s: cannot reach %s: %s" % (PROGRAM, args.url, exc))
    print("%s: done" % PROGRAM, flush=True)


if __name__ == "__main__":
    main()
"""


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
    ctx = ScriptContext(positions, robot)
    body: list[str] = []
    for i, step in enumerate(program.steps):
        body.append(f"# step {i + 1}: {step.type}")
        body += step.script(ctx)
    if not body:
        body = ["pass"]
    text = _HEADER.format(
        name=ident,  # ASCII: nothing in it can end the docstring or start an escape
        n=len(program.steps),
        loops_text=loops_text,
        base_url=base_url.replace('"', "%22").replace("\\", "%5C"),
        file=f"{ident}.py",
        program=program.name,
    )
    text += _CLIENT + script_methods() + _REPLAY  # each step type's client methods
    text += "".join(f"    {line}\n" for line in body)
    text += _FOOTER.format(base_url=base_url, loops=program.loops, ident=ident)
    return text
