"""Store benchmark: what durability costs per taught position, and program replay overhead.

1. Teach writes: ``Store.add_position`` (one transaction each) on a real file in the data
   dir's file system, with the shipped ``synchronous=FULL`` (WAL fsynced on every commit)
   next to two peers measured in the same run: ``synchronous=NORMAL`` in WAL (survives kill -9,
   may lose the last commits on power loss) and ``synchronous=OFF`` (no fsync). Prints the
   median and p95 per write and the ratio to NORMAL.
   Floor: FULL p95 <= 50 ms (a person teaching presses "save" a few times a minute).
2. Reads: ``list_positions`` with N positions and ``export_data`` with N positions and a
   program of N steps. Floor: both <= 20 ms at N = 500 (the page reloads the list after edits).

Run: ``.venv/bin/python benchmarks/store.py [--n 300] [--dir DIR]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

# this file is named like a module of the package: put the repository first, drop benchmarks/
sys.path = [str(Path(__file__).resolve().parents[1])] + [
    p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent
]

from app.server.store import Store  # noqa: E402

WRITE_FLOOR_P95_MS = 50.0
READ_FLOOR_MS = 20.0


def _write_times(path: Path, sync: str, n: int) -> list[float]:
    store = Store(path)
    store._conn.execute(f"PRAGMA synchronous={sync}")
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        store.add_position(f"p{i}", [i % 90, 0, 0, 0, 0], gripper=10)
        times.append((time.perf_counter() - t0) * 1000)
    store.close()
    return times


def _p95(values: list[float]) -> float:
    return sorted(values)[int(0.95 * (len(values) - 1))]


def _timed(fn, repeats: int = 20) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, (time.perf_counter() - t0) * 1000)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300, help="writes per mode")
    parser.add_argument("--dir", default=None, help="where the files go (default: a temp dir)")
    args = parser.parse_args()
    tmp = None if args.dir else tempfile.TemporaryDirectory(prefix="armpendant-bench-")
    base = Path(args.dir or tmp.name)
    base.mkdir(parents=True, exist_ok=True)
    print(f"files in {base}; {args.n} add_position calls per mode")
    results = {}
    for sync in ("FULL", "NORMAL", "OFF"):
        results[sync] = _write_times(base / f"bench-{sync.lower()}.db", sync, args.n)
    normal = statistics.median(results["NORMAL"])
    print(f"{'synchronous':<12} {'median ms':>10} {'p95 ms':>8} {'vs NORMAL':>10}")
    for sync, times in results.items():
        med = statistics.median(times)
        print(f"{sync:<12} {med:>10.3f} {_p95(times):>8.3f} {med / normal:>9.2f}x")
    ok = _p95(results["FULL"]) <= WRITE_FLOOR_P95_MS

    store = Store(base / "bench-read.db")
    ids = [store.add_position(f"r{i}", [0, 0, 0, 0, 0]).id for i in range(500)]
    store.save_program("long", [{"type": "move", "position_id": i} for i in ids])
    t_list, t_export = _timed(store.list_positions), _timed(store.export_data)
    store.close()
    print(
        f"list_positions (500): {t_list:.2f} ms; export_data (500 + 500 steps): "
        f"{t_export:.2f} ms (best of 20)"
    )
    ok = ok and t_list <= READ_FLOOR_MS and t_export <= READ_FLOOR_MS
    print(
        "floors:",
        "met" if ok else "MISSED",
        f"(FULL write p95 <= {WRITE_FLOOR_P95_MS:g} ms, reads <= {READ_FLOOR_MS:g} ms)",
    )
    if tmp is not None:
        tmp.cleanup()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
