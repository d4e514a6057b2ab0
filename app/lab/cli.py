"""``armpendant lab``: the lab page for every arm on one broker; ``armpendant lab-acl``: an
ACL for that broker."""

from __future__ import annotations

import argparse
import contextlib
import logging
import secrets
import sys

from app.server.settings import is_loopback

from . import config


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "lab",
        help="serve the lab page: every arm on the broker, stop one or all",
        description="Subscribe to every arm on the broker and serve the lab page (docs/lab.md).",
    )
    config.add_options(p, bridge=False)
    p.add_argument("--host", default="127.0.0.1", help="bind address (default loopback)")
    p.add_argument("--port", type=int, default=8100)
    p.add_argument("--token", default=None, help="page token (generated off loopback)")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME")
    p.add_argument("--log-level", default="warning")
    p.set_defaults(func=serve_lab)

    a = sub.add_parser(
        "lab-acl",
        help="print a mosquitto ACL for a lab of arms",
        description="Print a mosquitto ACL: each arm (its broker username) publishes only its "
        "own tree; --lab accounts watch and E-stop all; --teacher accounts may send every "
        "command; --student accounts read only.",
    )
    a.add_argument("arms", nargs="+", metavar="ARM")
    a.add_argument("--lab", action="append", default=None, metavar="USER")
    a.add_argument("--teacher", action="append", default=[], metavar="USER")
    a.add_argument("--student", action="append", default=None, metavar="USER")
    a.set_defaults(func=print_acl)


def print_acl(args: argparse.Namespace) -> int:
    from .acl import acl_text

    try:
        text = acl_text(
            args.arms,
            labs=args.lab or ["lab"],
            teachers=args.teacher,
            students=args.student if args.student is not None else ["student"],
        )
    except ValueError as exc:
        print(f"armpendant: {exc}", file=sys.stderr)
        return 2
    print(text)
    return 0


def serve_lab(args: argparse.Namespace) -> int:
    import uvicorn

    from .server import create_lab_app

    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s %(message)s")
    logging.getLogger("armpendant.lab").setLevel(logging.INFO)
    try:
        cfg = config.from_args(args)
    except ValueError as exc:
        print(f"armpendant: {exc}", file=sys.stderr, flush=True)
        return 2
    if cfg is None:
        print("armpendant: lab needs the broker: --mqtt mqtt://host[:port]", file=sys.stderr)
        return 2
    token = args.token or (None if is_loopback(args.host) else secrets.token_urlsafe(18))
    app = create_lab_app(cfg, host=args.host, token=token, allow_hosts=tuple(args.allow_host))
    shown = args.host if args.host not in ("0.0.0.0", "::") else "127.0.0.1"
    query = f"?token={token}" if token else ""
    print(f"armpendant: lab page  http://{shown}:{args.port}/{query}", flush=True)
    print(f"armpendant: broker    {cfg.display}", flush=True)
    config_ = uvicorn.Config(app, host=args.host, port=args.port, log_level=args.log_level)
    with contextlib.suppress(KeyboardInterrupt):
        uvicorn.Server(config_).run()
    return 0
