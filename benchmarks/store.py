"""Store benchmark: what durability costs per taught position, and program replay overhead.

1. Teach writes: ``Store.add_position`` (one transaction each) on a real file in the data
   dir's file system, with the shipped ``synchronous=FULL`` (WAL fsynced on every commit)
   next to two peers measured in the same run: ``synchronous=NORMAL`` in WAL (survives kill -9,
   may lose the last commits on power loss) and ``synchronous=OFF`` (no fsync). Prints the
   median and p95 per write and the ratio to NORMAL.
   Floor: FULL p95 <= 50 ms (a person teaching presses "save" a few times a minute).
2. Reads: ``list_positions`` with N positions and ``export_data`` with N positions and a
   program of N steps. Floor: both <= 20 ms at N = 500 (the page reloads the list after edits).
3. Import of 10,000 positions (``import_data``: checked first, one transaction, one name
   query, ``executemany``) next to two peers in the same run: the old per-row way (a name
   check and a ``MAX(ord)`` query per row, quadratic) on 2,500 rows, and a plain sqlite
   ``executemany`` of the same rows (the floor). Floor: 10,000 positions < 2 s.

Run: ``.venv/bin/python benchmarks/store.py [--n 300] [--dir DIR]``.
"""

from __future__ import annotations

import argparse
import json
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
IMPORT_ROWS = 10_000
IMPORT_FLOOR_S = 2.0


def _rows(n: int) -> list[dict]:
    return [{"name": f"imp{i}", "joints": [i % 90, 1, 2, 3, 4], "gripper": 10.0} for i in range(n)]


def _import_times(base: Path) -> dict[str, tuple[int, float]]:
    """{label: (rows, seconds)} for the shipped import and its two peers."""
    out = {}
    store = Store(base / "bench-import.db")
    t0 = time.perf_counter()
    store.import_data({"positions": _rows(IMPORT_ROWS)})
    out["import_data"] = (IMPORT_ROWS, time.perf_counter() - t0)
    store.close()

    old_rows = IMPORT_ROWS // 4
    store = Store(base / "bench-import-old.db")
    t0 = time.perf_counter()
    with store._tx() as conn:  # what the old import did per row, in its one transaction
        for row in _rows(old_rows):
            store._insert_position(conn, row["name"], row["joints"], row["gripper"])
    out["old per-row"] = (old_rows, time.perf_counter() - t0)
    store.close()

    store = Store(base / "bench-import-floor.db")
    t0 = time.perf_counter()
    with store._tx() as conn:
        conn.executemany(
            "INSERT INTO positions (name, joints, gripper, ord, updated) VALUES (?,?,?,?,?)",
            [
                (r["name"], json.dumps(r["joints"]), r["gripper"], i, 0.0)
                for i, r in enumerate(_rows(IMPORT_ROWS))
            ],
        )
    out["sqlite executemany"] = (IMPORT_ROWS, time.perf_counter() - t0)
    store.close()
    return out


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

    imports = _import_times(base)
    floor_s = imports["sqlite executemany"][1]
    new_s = imports["import_data"][1]
    print("import (one transaction each):")
    for label, (n, secs) in imports.items():
        print(
            f"  {label:<19} {n:>6} rows {secs:8.3f} s  {secs / n * 1e6:8.1f} us/row  "
            f"{secs / floor_s:6.1f}x the executemany floor"
        )
    old_n, old_s = imports["old per-row"]
    print(
        f"  old per-row at {old_n} rows already {old_s / new_s:.1f}x the new import of "
        f"{IMPORT_ROWS} (it grows with rows^2); floor {IMPORT_ROWS} rows < {IMPORT_FLOOR_S:g} s: "
        f"{'PASS' if new_s < IMPORT_FLOOR_S else 'FAIL'}"
    )
    ok = ok and new_s < IMPORT_FLOOR_S
    print(
        "floors:",
        "met" if ok else "MISSED",
        f"(FULL write p95 <= {WRITE_FLOOR_P95_MS:g} ms, reads <= {READ_FLOOR_MS:g} ms, "
        f"import of {IMPORT_ROWS} < {IMPORT_FLOOR_S:g} s)",
    )
    if tmp is not None:
        tmp.cleanup()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
