"""Who may move the arm: the control lock (one client at a time) and the bearer token."""

from __future__ import annotations

import ipaddress
import secrets
import time
from collections.abc import Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

from .errors import Refusal

MAX_CLIENT_ID = 64


@dataclass
class ControlLock:
    """One client holds control; the others watch. Takeover is explicit (and announced)."""

    owner: str | None = None
    owner_name: str | None = None
    since: float = 0.0

    def snapshot(self) -> dict:
        return {"owner": self.owner, "owner_name": self.owner_name}

    def ensure(self, client_id: str, name: str | None = None) -> None:
        """Grant control to the first client that changes something; refuse the others."""
        if self.owner is None:
            self.owner, self.owner_name, self.since = client_id, name, time.time()
            return
        if self.owner != client_id:
            who = self.owner_name or self.owner
            raise Refusal(
                "not_in_control",
                f"client {who!r} holds control; watch, or send a takeover to take it",
                allowed={
                    "owner": self.owner,
                    "owner_name": self.owner_name,
                    "actions": ["takeover"],
                },
            )
        if name:
            self.owner_name = name

    def acquire(self, client_id: str, name: str | None = None) -> None:
        self.ensure(client_id, name)

    def release(self, client_id: str) -> bool:
        if self.owner != client_id:
            return False
        self.owner = self.owner_name = None
        return True

    def takeover(self, client_id: str, name: str | None = None) -> str | None:
        """Take control whoever holds it; returns the previous owner."""
        previous = self.owner
        self.owner, self.owner_name, self.since = client_id, name, time.time()
        return previous


def check_client_id(client_id: str | None) -> str:
    if client_id is None or client_id == "":
        return "anonymous"
    if len(client_id) > MAX_CLIENT_ID or not client_id.isprintable():
        raise Refusal(
            "validation",
            f"client_id must be 1..{MAX_CLIENT_ID} printable characters",
            allowed={"max_length": MAX_CLIENT_ID},
            status=422,
        )
    return client_id


def check_token(expected: str | None, presented: str | None) -> None:
    """Raise ``unauthorized`` unless no token is configured or ``presented`` matches it."""
    if expected is None:
        return
    if presented is None or not secrets.compare_digest(presented.encode(), expected.encode()):
        raise Refusal(
            "unauthorized",
            "this server needs a token: send 'Authorization: Bearer TOKEN' "
            "(printed by 'armpendant serve' at start)",
            status=401,
        )


def bearer(header: str | None) -> str | None:
    if not header:
        return None
    scheme, _, value = header.partition(" ")
    return value.strip() if scheme.lower() == "bearer" else None


def origin_allowed(origin: str | None, host: str | None, allowed: tuple[str, ...] = ()) -> bool:
    """Browsers send ``Origin``: only the pendant's own page (same host:port) or an origin
    allowed with ``--cors`` may change anything. Non-browser clients send none."""
    if origin is None:
        return True
    if origin in allowed:
        return True
    try:
        netloc = urlsplit(origin).netloc
    except ValueError:
        return False
    return bool(netloc) and netloc == (host or "")


FOREIGN_ORIGIN = (
    "requests from web pages on other origins may not change anything; "
    "start 'armpendant serve --cors ORIGIN' to allow one"
)


# DNS rebinding: a page of another site whose name the attacker re-points at 127.0.0.1 is, to
# the browser, same-origin with itself, so Origin matches Host; only the Host name tells.
LOOPBACK_NAMES = frozenset({"localhost"})


def host_name(header: str) -> str | None:
    """The name in a ``Host`` header, lower case, without port or brackets or a final dot:
    ``'Pendant.lab:8000'`` -> ``'pendant.lab'``, ``'[::1]:8000'`` -> ``'::1'``; None if bad."""
    h = header.strip().lower()
    if h.startswith("["):
        name, close, rest = h[1:].partition("]")
        if not close or rest[:1] not in ("", ":"):
            return None
        port = rest[1:]
    else:
        name, _, port = h.partition(":")
    if port and not port.isdigit():
        return None
    return name.rstrip(".") or None


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def host_names(bound: str, allowed: Iterable[str] = ()) -> frozenset[str]:
    """The names (not IP addresses: those are always accepted) this server answers to:
    ``localhost``, the bound address when it is a name, and each ``--allow-host``."""
    names = set(LOOPBACK_NAMES)
    for given in (bound, *allowed):
        name = host_name(given) if given else None
        if name and not _is_ip(name):
            names.add(name)
    return frozenset(names)


def host_allowed(header: str | None, names: frozenset[str]) -> bool:
    """Accept a Host that is one of ``names`` or an IP literal, with or without a port.

    An IP literal is safe: a browser sends the address it connected to, so that address is
    this machine's (rebinding needs a DNS name). No Host at all is a non-browser client."""
    if header is None:
        return True
    name = host_name(header)
    return name is not None and (name in names or _is_ip(name))


def foreign_host(header: str | None, names: frozenset[str]) -> tuple[str, dict]:
    """The message and ``allowed`` of a refused Host."""
    listed = ", ".join(sorted(names))
    message = (
        f"Host {header!r} is not a name of this server (accepted: {listed} and IP addresses, "
        "with any port); start 'armpendant serve --allow-host NAME' to accept another name"
    )
    return message, {"hosts": sorted(names), "ip_addresses": True, "option": "--allow-host NAME"}
