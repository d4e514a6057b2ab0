"""Who may move the arm: the control lock (one client at a time) and the bearer token."""

from __future__ import annotations

import secrets
import time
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
