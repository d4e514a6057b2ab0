"""CRC-8/SMBUS (poly 0x07, init 0, no reflection, no xor) and the ``BODY*HH`` line framing."""

from __future__ import annotations


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        out.append(c)
    return tuple(out)


_TABLE = _table()
_HEX = frozenset(b"0123456789ABCDEF")


def crc8(data: bytes | str) -> int:
    """CRC-8/SMBUS of ``data``; ``crc8(b"123456789") == 0xF4``."""
    if isinstance(data, str):
        data = data.encode("ascii")
    c = 0
    for b in data:
        c = _TABLE[c ^ b]
    return c


def with_crc(body: str) -> str:
    """``body`` plus ``*HH`` (no newline)."""
    return f"{body}*{crc8(body):02X}"


def split_crc(line: bytes) -> tuple[bytes, bool | None]:
    """Split a line (without newline) into its body and the checksum verdict.

    Returns ``(body, None)`` when the line carries no ``*``, ``(body, True)`` when ``*HH`` matches
    and ``(body, False)`` when it is malformed (not exactly two upper-case hex digits) or wrong.
    """
    star = line.find(b"*")
    if star < 0:
        return line, None
    body, tail = line[:star], line[star + 1 :]
    if len(tail) != 2 or not all(b in _HEX for b in tail):
        return body, False
    return body, int(tail, 16) == crc8(body)
