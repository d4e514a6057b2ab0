"""kill -9 at random moments while a process writes through the store loses nothing committed.

The writer prints a line only after the store call returned (= committed); the parent kills it
with SIGKILL after a random number of acknowledgements (also mid-write, since the writer never
pauses), reopens the file, and checks that every acknowledged write is there and that
``PRAGMA integrity_check`` passes. Several rounds append to the same file.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from app.server.store import Store

REPO = Path(__file__).resolve().parents[2]

WRITER = r"""
import sys
from app.server.store import Store

store = Store(sys.argv[1])
tag = sys.argv[2]
print("ready", flush=True)
i = 0
while True:
    name = f"{tag}-{i}"
    pos = store.add_position(name, [i % 90, -(i % 60), i % 45, 0.5, i % 7], gripper=i % 50)
    if i % 5 == 4:
        store.update_position(pos.id, joints=[1, 2, 3, 4, i % 80])
        print("upd", name, i % 80, flush=True)
    if i % 7 == 6:
        store.save_program(f"prog-{name}", [{"type": "move", "position_id": pos.id},
                                            {"type": "wait", "seconds": 0.1}], loops=2)
        print("prog", name, flush=True)
    print("pos", name, flush=True)
    i += 1
"""


def _run_and_kill(db: Path, tag: str, acks_before_kill: int) -> list[list[str]]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(db), tag],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
        bufsize=1,
    )
    acks: list[list[str]] = []
    deadline = time.monotonic() + 60
    try:
        assert proc.stdout.readline().strip() == "ready"
        while len(acks) < acks_before_kill and time.monotonic() < deadline:
            line = proc.stdout.readline()
            assert line, "writer died on its own"
            acks.append(line.split())
    finally:
        proc.send_signal(signal.SIGKILL)
        # Lines already written before the kill are acknowledged too: read them all.
        rest = proc.stdout.read()
        proc.wait(timeout=10)
    acks.extend(line.split() for line in rest.splitlines() if line.strip())
    assert proc.returncode == -signal.SIGKILL
    return acks


def _check(db: Path, acks: list[list[str]]) -> None:
    store = Store(db)
    try:
        assert store.integrity_check() == "ok"
        for ack in acks:
            if ack[0] == "pos":
                assert store.find_position(ack[1]) is not None, ack
            elif ack[0] == "upd":
                assert store.find_position(ack[1]).joints == [1, 2, 3, 4, float(ack[2])], ack
            elif ack[0] == "prog":
                prog = store.find_program(f"prog-{ack[1]}")
                assert prog is not None and len(prog.steps) == 2, ack
    finally:
        store.close()


def test_sigkill_during_writes_loses_nothing_committed(tmp_path):
    db = tmp_path / "kill.db"
    rng = random.Random(int(os.environ.get("ARMPENDANT_SEED", time.time_ns() % 10**6)))
    all_acks: list[list[str]] = []
    for round_no in range(8):
        acks = _run_and_kill(db, f"r{round_no}", rng.randint(1, 120))
        assert acks, "no write was acknowledged"
        all_acks.extend(acks)
        _check(db, all_acks)  # earlier rounds' data must still be there too
    assert sum(a[0] == "pos" for a in all_acks) >= 8
