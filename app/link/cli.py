"""``armpendant sim --pty`` and ``armpendant crc "LINE"``."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from app.link.crc import with_crc


def register(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="run the simulated arm on a pseudo-terminal")
    sim.add_argument("--pty", action="store_true", help="serve on a new pty (the only transport)")
    sim.add_argument("--baud", type=int, default=115200, help="baud rate to pace the wire at")
    sim.add_argument("--robot", default=None, help="robot TOML (default: thangs5)")
    sim.set_defaults(func=_run_sim)
    crc = sub.add_parser("crc", help='print a command line with its checksum: crc "M 0 0 0 0 0"')
    crc.add_argument("line", help="command body, without *HH")
    crc.set_defaults(func=_run_crc)


def _run_crc(args: argparse.Namespace) -> int:
    print(with_crc(args.line.strip()))
    return 0


def _run_sim(args: argparse.Namespace) -> int:
    from app.link.pty_sim import start_pty_sim

    sim = start_pty_sim(args.baud, robot_file=args.robot)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    print(f"PTY {sim.path}", flush=True)
    print(f"(stable symlink: {sim.link_path}; {args.baud} baud; Ctrl-C to stop)", file=sys.stderr)
    try:
        while not done.wait(0.5):
            pass
    finally:
        sim.stop()
    return 0
