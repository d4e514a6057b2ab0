"""Where the pendant's files live, in a source checkout and in an installed wheel."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path


def static_dir() -> Path:
    """The pendant page's directory (repo ``static/`` or the wheel's ``app/static``)."""
    return Path(str(resources.files("app.static")))


def data_dir(explicit: str | os.PathLike[str] | None = None) -> Path:
    """Directory for the SQLite store and the last-pose file; created if missing."""
    if explicit:
        path = Path(explicit)
    elif os.environ.get("ARMPENDANT_DATA"):
        path = Path(os.environ["ARMPENDANT_DATA"])
    else:
        base = Path(os.environ.get("XDG_DATA_HOME", Path.home() / ".local" / "share"))
        path = base / "armpendant"
    path.mkdir(parents=True, exist_ok=True)
    return path
