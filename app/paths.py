"""Where the pendant's files live (source checkout or installed wheel), and the lock that
keeps one server per data directory."""

from __future__ import annotations

import json
import os
import sys
import time
from importlib import resources
from pathlib import Path


def static_dir() -> Path:
    """The pendant page's directory (repo ``static/`` or the wheel's ``app/static``)."""
    return Path(str(resources.files("app.static")))


def data_dir(explicit: str | os.PathLike[str] | None = None, create: bool = True) -> Path:
    """Directory for the SQLite store and the last-pose file; created if missing (unless
    ``create`` is false: only to read what is there)."""
    if explicit:
        path = Path(explicit)
    elif os.environ.get("ARMPENDANT_DATA"):
        path = Path(os.environ["ARMPENDANT_DATA"])
    else:
        base = Path(os.environ.get("XDG_DATA_HOME", Path.home() / ".local" / "share"))
        path = base / "armpendant"
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path


LOCK_NAME = "armpendant.lock"
_held: dict[str, int] = {}  # data directory (real path) -> the open, flock'ed lock file


class DataDirLocked(RuntimeError):
    """Another process holds the data directory: two servers would share one store."""


def lock_data_dir(path: os.PathLike[str] | str, **holder: object) -> Path:
    """Lock ``path`` for this process's lifetime (``flock`` on ``armpendant.lock`` in it).

    The file says who holds it (PID, command, and what ``holder`` adds, such as the port).
    The kernel drops the lock when the process ends, however it ends: a crash never blocks a
    restart. Locking a directory this process holds already is a no-op. Raises
    :class:`DataDirLocked` naming the holder when another process has it.
    """
    import fcntl  # POSIX only, as the serial ports and ptys the server drives

    key = os.path.realpath(path)
    if key in _held:
        return Path(key) / LOCK_NAME
    lock_path = Path(key) / LOCK_NAME
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
        os.close(fd)
        raise DataDirLocked(_locked_message(key, text)) from None
    info = {"pid": os.getpid(), **holder, "command": " ".join(sys.argv), "since": time.time()}
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
    _held[key] = fd
    return lock_path


def _locked_message(directory: str, text: str) -> str:
    try:
        info = json.loads(text)
    except ValueError:
        info = {}
    info = info if isinstance(info, dict) else {}
    who = f"PID {info.get('pid', '?')}"
    if info.get("port") is not None:
        who += f", port {info['port']}"
    if info.get("command"):
        who += f", command {info['command']!r}"
    return (
        f"the data directory {directory} is in use by another armpendant server ({who}): "
        "stop that one, or give this one another --data directory"
    )
