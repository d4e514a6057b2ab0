"""Fault injection on the simulated arm's wire: drop or corrupt bytes in either direction."""

from __future__ import annotations

import random
import threading
from dataclasses import dataclass, field


@dataclass
class _Direction:
    skip: int = 0  # bytes to let through before drop_next / corrupt_next start
    drop_next: int = 0
    corrupt_next: int = 0
    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    dropped: int = 0
    corrupted: int = 0


@dataclass
class Faults:
    """Thread-safe fault plan. ``direction`` is ``"rx"`` (host to arm) or ``"tx"`` (arm to host).

    ``drop_next(n)`` / ``corrupt_next(n)`` hit the next n bytes; the rates hit each byte with that
    probability (seeded, so a failing test replays). A corrupted byte has one to eight bits flipped
    but is never turned into ``\\n`` (so a line stays one line).
    """

    seed: int = 0
    _dirs: dict[str, _Direction] = field(
        default_factory=lambda: {"rx": _Direction(), "tx": _Direction()}
    )

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)
        self._lock = threading.Lock()

    def drop_next(self, n: int, direction: str = "rx", after: int = 0) -> None:
        """Drop n bytes, starting ``after`` bytes from now."""
        with self._lock:
            d = self._dirs[direction]
            d.drop_next, d.skip = d.drop_next + n, after

    def corrupt_next(self, n: int, direction: str = "rx", after: int = 0) -> None:
        """Corrupt n bytes, starting ``after`` bytes from now."""
        with self._lock:
            d = self._dirs[direction]
            d.corrupt_next, d.skip = d.corrupt_next + n, after

    def set_rates(self, drop: float = 0.0, corrupt: float = 0.0, direction: str = "rx") -> None:
        with self._lock:
            d = self._dirs[direction]
            d.drop_rate, d.corrupt_rate = drop, corrupt

    def clear(self) -> None:
        with self._lock:
            for d in self._dirs.values():
                d.drop_next = d.corrupt_next = d.skip = 0
                d.drop_rate = d.corrupt_rate = 0.0

    def counts(self, direction: str = "rx") -> tuple[int, int]:
        """(dropped, corrupted) so far."""
        d = self._dirs[direction]
        return d.dropped, d.corrupted

    def active(self) -> bool:
        return any(
            d.drop_next or d.corrupt_next or d.drop_rate or d.corrupt_rate
            for d in self._dirs.values()
        )

    def apply(self, data: bytes, direction: str) -> bytes:
        if not self.active():
            return data
        out = bytearray()
        with self._lock:
            d = self._dirs[direction]
            for b in data:
                if d.skip and (d.drop_next or d.corrupt_next):
                    d.skip -= 1
                    out.append(b)
                    continue
                if d.drop_next or (d.drop_rate and self._rng.random() < d.drop_rate):
                    d.drop_next = max(0, d.drop_next - 1)
                    d.dropped += 1
                    continue
                if d.corrupt_next or (d.corrupt_rate and self._rng.random() < d.corrupt_rate):
                    d.corrupt_next = max(0, d.corrupt_next - 1)
                    d.corrupted += 1
                    b = self._flip(b)
                out.append(b)
        return bytes(out)

    def _flip(self, b: int) -> int:
        while True:
            c = b ^ self._rng.randrange(1, 256)
            if c != 0x0A:
                return c
