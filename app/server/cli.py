"""``armpendant serve``: the pendant server (REST, WebSocket, page, 3D view) on one port."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from pathlib import Path

from app.lab import config as lab_config

from .settings import Settings, is_loopback

DEFAULT_BAUD = 115200
SWITCH_INTERVAL_S = 0.0005  # Python's default is 0.005


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="run the pendant server (page, API, 3D view)",
        description="Serve the teach pendant page, its REST/WebSocket API and "
        "the 3D view, driving the arm on --serial.",
    )
    p.add_argument(
        "--serial",
        default=None,
        help="'sim' (built-in simulated arm), a port such as /dev/ttyUSB0, "
        "or any pyserial URL (default: the port last chosen in the page, else sim)",
    )
    p.add_argument(
        "--baud", type=int, default=None, help="115200 (USB) or 9600 (HC-05); default 115200"
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="bind address (default loopback; any other needs a token)",
    )
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--data", default=None, help="data directory (SQLite store, last pose)")
    p.add_argument(
        "--token",
        default=None,
        help="bearer token for state-changing requests (generated off loopback)",
    )
    p.add_argument("--robot", default=None, help="robot file (default: the shipped thangs5)")
    p.add_argument(
        "--keepout",
        default=None,
        metavar="FILE",
        help="keep-out zones from this TOML file (a [keepout] section as in a robot file), "
        "instead of the robot file's",
    )
    p.add_argument(
        "--no-viewer", dest="viewer", action="store_false", help="do not start the 3D view"
    )
    p.add_argument(
        "--viser-port",
        type=int,
        default=0,
        help="loopback port of the 3D view's own server (default: a free one); it is used "
        "only through the pendant's /viser/",
    )
    p.add_argument(
        "--cors",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="allow this browser origin (CORS is closed by default)",
    )
    p.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="accept requests for this Host name (localhost and IP addresses always are); "
        "needed to reach the server by a DNS name, e.g. --allow-host pendant.lab",
    )
    p.add_argument(
        "--deadman-ms",
        type=int,
        default=500,
        help="hold-to-jog: stop after this long without a heartbeat",
    )
    p.add_argument(
        "--control-grace-s",
        type=float,
        default=10.0,
        help="release control held by a client with no WebSocket and no request for this long",
    )
    p.add_argument(
        "--ssl-certfile",
        default=None,
        metavar="PEM",
        help="serve https (and wss) with this certificate: a phone installs the pendant as an "
        "app, with its offline page, only from an https address (see docs/install-app.md)",
    )
    p.add_argument("--ssl-keyfile", default=None, metavar="PEM", help="the certificate's key")
    p.add_argument("--log-level", default="warning")
    lab_config.add_options(p, bridge=True)
    p.set_defaults(func=serve)


def tls_files(args: argparse.Namespace) -> tuple[str, str] | None:
    """``(certfile, keyfile)`` for https, None for plain http; ValueError says what is wrong."""
    cert, key = args.ssl_certfile, args.ssl_keyfile
    if cert is None and key is None:
        return None
    if cert is None or key is None:
        raise ValueError("https needs both --ssl-certfile and --ssl-keyfile")
    for flag, path in (("--ssl-certfile", cert), ("--ssl-keyfile", key)):
        if not Path(path).is_file():
            raise ValueError(f"{flag} {path}: no such file")
    return cert, key


def link_choice(args: argparse.Namespace) -> tuple[str, int]:
    """``--serial``/``--baud`` if given, else the port last switched to (POST /link, kept in
    the data directory), else the simulated arm at 115200."""
    if args.serial is not None:
        return args.serial, args.baud or DEFAULT_BAUD
    from app.paths import data_dir

    from .link_memory import remembered

    port, baud = remembered(data_dir(args.data, create=False)) or ("sim", DEFAULT_BAUD)
    return port, args.baud or baud


def settings_from_args(args: argparse.Namespace) -> Settings:
    keepout = None
    if getattr(args, "keepout", None):
        from kinematics.model import read_keepout_file

        try:
            keepout = read_keepout_file(args.keepout)
        except ValueError as exc:
            raise ValueError(f"--keepout {args.keepout}: {exc}") from None
    serial, baud = link_choice(args)
    return Settings(
        serial=serial,
        baud=baud,
        host=args.host,
        port=args.port,
        data_dir=Path(args.data) if args.data else None,
        robot_file=Path(args.robot) if args.robot else None,
        token=args.token,
        viewer=args.viewer,
        viser_port=args.viser_port,
        cors_origins=tuple(args.cors),
        allow_hosts=tuple(args.allow_host),
        deadman_s=max(100, args.deadman_ms) / 1000.0,
        control_grace_s=max(0.1, args.control_grace_s),
        keepout=keepout,
        mqtt=lab_config.from_args(args, default_url=_own_url(args)),
    ).with_token()


def _own_url(args: argparse.Namespace) -> str:
    """This pendant's page, for the lab page's link to it."""
    host = args.host if args.host not in ("0.0.0.0", "::") else "127.0.0.1"
    shown = f"[{host}]" if ":" in host else host
    scheme = "https" if getattr(args, "ssl_certfile", None) else "http"
    return f"{scheme}://{shown}:{args.port}/"


def banner(settings: Settings, scheme: str = "http") -> list[str]:
    host = settings.host if settings.host not in ("0.0.0.0", "::") else "127.0.0.1"
    shown = f"[{host}]" if ":" in host else host
    query = f"?token={settings.token}" if settings.token else ""
    lines = [
        f"armpendant: pendant page  {scheme}://{shown}:{settings.port}/{query}",
        f"armpendant: API docs      {scheme}://{shown}:{settings.port}/docs",
    ]
    if settings.viewer:
        lines.append(f"armpendant: 3D view       {scheme}://{shown}:{settings.port}/viser/")
    lines.append(f"armpendant: arm on {settings.serial} at {settings.baud} baud")
    if settings.mqtt is not None:
        lines.append(f"armpendant: lab link {settings.mqtt.display} as {settings.mqtt.arm}")
    if settings.token:
        lines.append(
            f"armpendant: token {settings.token}  (scripts send 'Authorization: Bearer "
            "<token>'; the page URL above carries it once, or the page asks for it)"
        )
    if not is_loopback(settings.host):
        lines.append(f"armpendant: listening on {settings.host}: reachable from the network")
        names = ", ".join(settings.allow_hosts) or "none"
        lines.append(
            "armpendant: reach it by IP address, localhost or a name given with --allow-host "
            f"(given: {names})"
        )
    return lines


def serve(args: argparse.Namespace) -> int:
    import uvicorn

    from app.paths import DataDirLocked, data_dir, lock_data_dir

    from .app import create_app

    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s %(message)s")
    # lost links, E-stops, takeovers: one line each, whatever --log-level says for the rest
    events = logging.getLogger("armpendant.events")
    events.setLevel(min(logging.INFO, logging.getLogger().getEffectiveLevel()))
    try:
        settings = settings_from_args(args)
    except ValueError as exc:  # a bad --keepout file or --mqtt: which, and what is allowed
        print(f"armpendant: {exc}", file=sys.stderr, flush=True)
        return 2
    try:
        tls = tls_files(args)
    except ValueError as exc:
        print(f"armpendant: {exc}", file=sys.stderr, flush=True)
        return 2
    try:  # one server per data directory: two would share (and fight over) the last pose
        lock_data_dir(data_dir(settings.data_dir), host=settings.host, port=settings.port)
    except DataDirLocked as exc:
        print(f"armpendant: {exc}", file=sys.stderr, flush=True)
        return 1
    app = create_app(settings)
    for line in banner(settings, "https" if tls else "http"):
        print(line, flush=True)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level=args.log_level,
        ws_max_size=1 << 23,  # big junk gets an error reply, not a dropped socket
        ws_ping_interval=20,
        lifespan="on",
        ssl_certfile=tls[0] if tls else None,
        ssl_keyfile=tls[1] if tls else None,
    )
    # CPU-bound work in a thread (a straight-line plan) would otherwise keep the GIL from the
    # event loop for 5 ms at each hand-over, several per request: an E-stop would wait
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    with contextlib.suppress(KeyboardInterrupt):  # re-raised by uvicorn after a clean stop
        uvicorn.Server(config).run()
    return 0
