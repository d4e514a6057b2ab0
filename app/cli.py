"""The ``armpendant`` command line: each subsystem registers its own subcommands."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# Each module defines ``register(subparsers)`` that adds its subcommands with
# ``set_defaults(func=handler)``; a handler takes the parsed args and returns an exit code.
_COMMAND_MODULES = (
    "app.server.cli",  # serve
    "app.link.cli",  # sim, crc
    "app.kin_cli",  # fk, ik, verify, calibrate, urdf
    "app.bringup_cli",  # ports, doctor, flash
    "app.camera.cli",  # camera targets, camera calibrate, camera locate
    "app.lab.cli",  # lab, lab-acl
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armpendant",
        description="Web teach pendant and digital twin for a 5-axis hobby-servo arm.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
