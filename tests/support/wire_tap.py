"""Every line the simulated arm's interpreter receives, recorded as it arrives: a tap on the
real arm (it still answers each line), so a test can say what reached the wire."""

from __future__ import annotations

import threading

SETTINGS = ("$T", "$L", "$E", "$S")  # the settings lines (EEPROM writes and the query)


REALTIME = {0x21: "!", 0x3F: "?", 0x18: "^X"}


class LineTap:
    """``since``: the lines the interpreter ran; ``arrived``: what came over the wire, in its
    order (a realtime byte is a token of its own, each line one token)."""

    def __init__(self, arm) -> None:
        self._lines: list[str] = []
        self._arrived: list[str] = []
        self._partial = bytearray()
        self._lock = threading.Lock()
        execute, receive = arm.execute, arm.receive

        def wire(data: bytes) -> None:
            with self._lock:
                for b in data:
                    if b in REALTIME:
                        self._arrived.append(REALTIME[b])
                    elif b == 0x0A:
                        self._arrived.append(self._partial.decode("ascii", "replace").split("*")[0])
                        self._partial.clear()
                    else:
                        self._partial.append(b)
            receive(data)

        arm.receive = wire

        def tap(raw: bytes) -> list[str]:
            with self._lock:
                self._lines.append(raw.decode("ascii", "replace").split("*")[0])
            return execute(raw)

        arm.execute = tap  # the arm's own interpreter answers: nothing is faked

    def mark(self) -> int:
        with self._lock:
            return len(self._lines)

    def since(self, mark: int) -> list[str]:
        with self._lock:
            return list(self._lines[mark:])

    def arrived(self) -> list[str]:
        with self._lock:
            return list(self._arrived)

    def settings_since(self, mark: int) -> list[str]:
        return [line for line in self.since(mark) if line.startswith(SETTINGS)]
