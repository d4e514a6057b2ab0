"""Where the broker is and who we are to it: ``--mqtt URL`` and its companions, shared by
``armpendant serve`` (the bridge) and ``armpendant lab`` (the lab page)."""

from __future__ import annotations

import argparse
import os
import ssl
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlsplit

from . import topics

SCHEMES = {"mqtt": (1883, False), "mqtts": (8883, True)}
PASSWORD_ENV = "ARMPENDANT_MQTT_PASSWORD"


@dataclass(frozen=True)
class MqttConfig:
    host: str
    port: int = 1883
    tls: bool = False
    username: str | None = None
    password: str | None = field(default=None, repr=False)
    cafile: str | None = None  # mqtts: trust this CA (default: the system's)
    certfile: str | None = None  # a client certificate instead of (or with) a password
    keyfile: str | None = None
    arm: str | None = None  # the bridge: this arm's topic level
    pendant_url: str | None = None  # the bridge: the link the lab page shows for this arm

    @property
    def display(self) -> str:
        scheme = "mqtts" if self.tls else "mqtt"
        who = f"{self.username}@" if self.username else ""
        return f"{scheme}://{who}{self.host}:{self.port}"

    def tls_context(self) -> ssl.SSLContext | None:
        if not self.tls:
            return None
        ctx = ssl.create_default_context(cafile=self.cafile)
        if self.certfile:
            ctx.load_cert_chain(self.certfile, self.keyfile)
        return ctx


def parse_url(url: str) -> tuple[str, int, bool, str | None, str | None]:
    """``mqtt://[user[:password]@]host[:port]`` or ``mqtts://...``: host, port, tls, user,
    password; ValueError says what is allowed."""
    parts = urlsplit(url)
    if parts.scheme not in SCHEMES:
        raise ValueError(
            f"--mqtt {url!r}: the scheme must be mqtt:// (plain, port 1883) or mqtts:// (TLS, "
            "port 8883)"
        )
    if not parts.hostname:
        raise ValueError(f"--mqtt {url!r}: no broker host (e.g. mqtt://broker.lab:1883)")
    if parts.path not in ("", "/"):
        raise ValueError(f"--mqtt {url!r}: no path allowed after the host and port")
    default_port, tls = SCHEMES[parts.scheme]
    try:
        port = parts.port or default_port
    except ValueError:
        raise ValueError(f"--mqtt {url!r}: the port must be 1..65535") from None
    user = unquote(parts.username) if parts.username else None
    password = unquote(parts.password) if parts.password else None
    return parts.hostname, port, tls, user, password


def add_options(p: argparse.ArgumentParser, *, bridge: bool) -> None:
    """The ``--mqtt*`` options; ``bridge``: also the arm's name and its pendant's link."""
    g = p.add_argument_group("lab link (MQTT, docs/lab.md)")
    g.add_argument(
        "--mqtt",
        default=None,
        metavar="URL",
        help="the lab's broker, mqtt://host[:port] or mqtts://host[:port] (TLS)"
        + ("; off by default" if bridge else ""),
    )
    g.add_argument("--mqtt-user", default=None, metavar="NAME", help="broker username")
    g.add_argument(
        "--mqtt-password-file",
        default=None,
        metavar="FILE",
        help=f"file holding the broker password (or set {PASSWORD_ENV})",
    )
    g.add_argument("--mqtt-cafile", default=None, metavar="PEM", help="mqtts: trust this CA")
    g.add_argument("--mqtt-certfile", default=None, metavar="PEM", help="client certificate")
    g.add_argument("--mqtt-keyfile", default=None, metavar="PEM", help="its key")
    if bridge:
        g.add_argument(
            "--mqtt-arm",
            default=None,
            metavar="NAME",
            help="this arm's name in the topic tree (default: the MQTT username)",
        )
        g.add_argument(
            "--mqtt-pendant-url",
            default=None,
            metavar="URL",
            help="the link to this pendant shown on the lab page (default: from --host/--port)",
        )


def from_args(args: argparse.Namespace, *, default_url: str | None = None) -> MqttConfig | None:
    """The config the options describe, None without ``--mqtt``; ValueError says what is
    wrong and what is allowed."""
    if not getattr(args, "mqtt", None):
        return None
    host, port, tls, user, password = parse_url(args.mqtt)
    user = args.mqtt_user or user
    if args.mqtt_password_file:
        path = Path(args.mqtt_password_file)
        if not path.is_file():
            raise ValueError(f"--mqtt-password-file {path}: no such file")
        password = path.read_text().strip()
    password = password or os.environ.get(PASSWORD_ENV) or None
    for flag in ("mqtt_cafile", "mqtt_certfile", "mqtt_keyfile"):
        value = getattr(args, flag)
        if value and not Path(value).is_file():
            raise ValueError(f"--{flag.replace('_', '-')} {value}: no such file")
    if (args.mqtt_cafile or args.mqtt_certfile) and not tls:
        raise ValueError("certificates need TLS: use an mqtts:// URL")
    if bool(args.mqtt_certfile) != bool(args.mqtt_keyfile):
        raise ValueError("a client certificate needs both --mqtt-certfile and --mqtt-keyfile")
    arm = getattr(args, "mqtt_arm", None) or user
    if hasattr(args, "mqtt_arm"):
        if not arm:
            raise ValueError("the bridge needs the arm's name: --mqtt-arm NAME (or --mqtt-user)")
        topics.check_arm(arm)
    return MqttConfig(
        host=host,
        port=port,
        tls=tls,
        username=user,
        password=password,
        cafile=args.mqtt_cafile,
        certfile=args.mqtt_certfile,
        keyfile=args.mqtt_keyfile,
        arm=arm,
        pendant_url=getattr(args, "mqtt_pendant_url", None) or default_url,
    )
