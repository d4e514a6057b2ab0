"""Firmware figures: flash/RAM, simavr speed, and round trips on the emulated UNO vs the sim.

    .venv/bin/python benchmarks/firmware.py [--trials 200]

Prints the build's flash and RAM use (budget 80 % / 75 %), how fast the bridge runs the AVR
(simulated ms per wall ms, bridge CPU per simulated second, idle and powered), and the median /
p95 round trip of a realtime `?` status and of a 29-byte `J` line answered `ok`, on the emulated
firmware next to the Python simulated arm (the peer) measured in the same run over the same
raw-pyserial code, with the wire time of the bytes at 115200 baud.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.conformance.wire import ArmPort, framed
from tests.firmware.emulator import build_emulation, make, running


def cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().split()
    return (int(f[13]) + int(f[14])) / os.sysconf("SC_CLK_TCK")


def round_trips(port: ArmPort, trials: int) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {"status ?": [], "J line": []}
    port.reply("P 0 0 0 0 0 45")
    port.reply("$D 5000")
    for i in range(trials):
        t = time.perf_counter()
        port.status()
        out["status ?"].append(time.perf_counter() - t)
        t = time.perf_counter()
        port.write(framed(f"J {i % 50}.5 -45.6 7.8 90 -12.3"))
        assert port.replies()[-1] == "ok"
        out["J line"].append(time.perf_counter() - t)
    return out


def pct(xs: list[float], q: float) -> float:
    return sorted(xs)[min(len(xs) - 1, int(q * len(xs)))] * 1000


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=200)
    args = ap.parse_args()
    build_emulation()
    print(next(ln for ln in make("size").splitlines() if ln.startswith("flash:")))

    with running() as emu:
        port = ArmPort(emu.path)
        port.sync()
        for label, setup in (("limp", None), ("powered", "P 0 0 0 0 0 45")):
            if setup:
                port.reply(setup)
            port.reply("$R 100")
            c0, w0 = cpu_s(emu.proc.pid), time.monotonic()
            reports = 0
            while time.monotonic() - w0 < 2.0:
                reports += port.readline().startswith("<")
            c1, w1 = cpu_s(emu.proc.pid), time.monotonic()
            port.reply("$R 0")
            print(
                f"bridge {label}, 10 Hz reports: {c1 - c0:.2f} s CPU in {w1 - w0:.2f} s wall "
                f"({(c1 - c0) / (w1 - w0) * 100:.0f} % of a core); {reports} reports "
                f"(real time: {(w1 - w0) * 10:.0f})"
            )
        fw = round_trips(port, args.trials)
        port.close()

    from app.link.pty_sim import start_pty_sim

    sim = start_pty_sim(115200)
    try:
        port = ArmPort(sim.path)
        port.sync()
        peer = round_trips(port, args.trials)
        port.close()
    finally:
        sim.stop()

    wire = {"status ?": (1 + 62) * 10 / 115200, "J line": (33 + 3) * 10 / 115200}
    for name in fw:
        f_med, s_med = statistics.median(fw[name]) * 1000, statistics.median(peer[name]) * 1000
        print(
            f"{name:9s} firmware median {f_med:6.2f} ms p95 {pct(fw[name], 0.95):6.2f} | "
            f"sim median {s_med:6.2f} ms p95 {pct(peer[name], 0.95):6.2f} | "
            f"wire {wire[name] * 1000:.2f} ms | firmware/sim {f_med / s_med:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
