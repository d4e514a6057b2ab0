"""Who may move the arm: the control lock (one client at a time) and the bearer token."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import secrets
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from .errors import Refusal

MAX_CLIENT_ID = 64
ANONYMOUS = "anonymous"  # no id sent: may watch, stop and E-stop, never hold control
TAG_CHARS = 8


@dataclass
class ControlLock:
    """One client holds control; the others watch. Takeover is explicit (and announced).

    A client's id is its secret: the state and the events publish only a display name and a
    tag, an HMAC of the id under a key made at start, so nothing published lets another client
    act as the holder. A client learns it holds control by comparing the published ``owner``
    with its own tag (``tag_of``), which the server tells it (hello, ``GET /control``).
    Presence: ``seen`` on every request of the holder, ``sockets`` counts its open WebSockets;
    :meth:`gone_for` says how long the holder has had neither (for the grace release).
    """

    owner: str | None = None
    owner_name: str | None = None
    since: float = 0.0
    last_seen: float = 0.0  # time.monotonic() of the holder's last request or grant
    sockets: dict[str, int] = field(default_factory=dict)
    key: bytes = field(default_factory=lambda: secrets.token_bytes(16), repr=False)

    def tag_of(self, client_id: str | None) -> str | None:
        """The non-secret tag published for ``client_id`` (stable while the server runs)."""
        if client_id is None:
            return None
        mac = hmac.new(self.key, client_id.encode(), hashlib.sha256).hexdigest()
        return mac[:TAG_CHARS]

    def snapshot(self) -> dict:
        return {"owner": self.tag_of(self.owner), "owner_name": self.owner_name}

    def view(self, client_id: str) -> dict:
        """The published snapshot plus what only this client is told: its tag, and ``you``."""
        return {**self.snapshot(), "you": self.owner == client_id, "tag": self.tag_of(client_id)}

    def _grant(self, client_id: str, name: str | None) -> None:
        if client_id == ANONYMOUS:
            raise Refusal(
                "validation",
                "control needs a client id: send the 'X-Client-Id' header (WebSocket: client_id "
                "in hello), a random string of your own, kept secret",
                allowed={"max_length": MAX_CLIENT_ID},
                status=422,
            )
        self.owner, self.owner_name, self.since = client_id, name, time.time()
        self.last_seen = time.monotonic()

    def ensure(self, client_id: str, name: str | None = None) -> None:
        """Grant control to the first client that changes something; refuse the others."""
        if self.owner is None:
            self._grant(client_id, name)
            return
        if self.owner != client_id:
            who = self.owner_name or f"client {self.tag_of(self.owner)}"
            raise Refusal(
                "not_in_control",
                f"{who} holds control; watch, or send a takeover to take it",
                allowed={
                    "owner": self.tag_of(self.owner),
                    "owner_name": self.owner_name,
                    "actions": ["takeover"],
                },
            )
        self.last_seen = time.monotonic()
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
        self._grant(client_id, name)
        return previous

    # --- presence (grace release) ---------------------------------------------------------

    def seen(self, client_id: str | None) -> None:
        """A request from ``client_id``: the holder is still there."""
        if client_id is not None and client_id == self.owner:
            self.last_seen = time.monotonic()

    def socket_opened(self, client_id: str) -> None:
        self.sockets[client_id] = self.sockets.get(client_id, 0) + 1
        self.seen(client_id)

    def socket_closed(self, client_id: str) -> None:
        left = self.sockets.get(client_id, 0) - 1
        if left > 0:
            self.sockets[client_id] = left
        else:
            self.sockets.pop(client_id, None)
        self.seen(client_id)  # the grace period starts when the holder's last socket closes

    def gone_for(self, now: float) -> float:
        """Seconds the holder has had no open WebSocket and sent no request (0: present)."""
        if self.owner is None or self.sockets.get(self.owner, 0) > 0:
            return 0.0
        return max(0.0, now - self.last_seen)


def check_client_id(client_id: str | None) -> str:
    if client_id is None or client_id == "":
        return ANONYMOUS
    if len(client_id) > MAX_CLIENT_ID or not client_id.isprintable():
        raise Refusal(
            "validation",
            f"client_id must be 1..{MAX_CLIENT_ID} printable characters",
            allowed={"max_length": MAX_CLIENT_ID},
            status=422,
        )
    return client_id


def token_matches(expected: str | None, presented: str | None) -> bool:
    """No token configured, or ``presented`` is it (compared in constant time)."""
    if expected is None:
        return True
    return presented is not None and secrets.compare_digest(presented.encode(), expected.encode())


def check_token(expected: str | None, presented: str | None) -> None:
    """Raise ``unauthorized`` unless no token is configured or ``presented`` matches it."""
    if not token_matches(expected, presented):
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
