"""The arm's port and baud, remembered in the data directory for the next start.

``serve`` without ``--serial`` connects where the last switch from the page or the API went
(``POST /link``); ``--serial`` given on the command line wins, and is not written here.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

FILE = "link.json"


def remembered(data_dir: Path) -> tuple[str, int] | None:
    """``(port, baud)`` from the last switch, or None (none yet, or an unreadable file)."""
    try:
        data = json.loads((data_dir / FILE).read_text())
        port, baud = data["port"], data["baud"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if isinstance(port, str) and port and isinstance(baud, int) and baud > 0:
        return port, baud
    return None


def remember(data_dir: Path, port: str, baud: int) -> None:
    """Write atomically: a crash mid-write leaves the old file, never half a file."""
    tmp = data_dir / (FILE + ".tmp")
    tmp.write_text(json.dumps({"port": port, "baud": baud}))
    os.replace(tmp, data_dir / FILE)
