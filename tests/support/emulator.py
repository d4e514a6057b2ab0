"""The firmware in simavr: build it, run the bridge, read the servo pulses it records."""

from __future__ import annotations

import contextlib
import fcntl
import subprocess
import tempfile
import threading
import time
from pathlib import Path

from app.link.channels import Servo, load_channels
from tests.conftest import REPO, require_tool
from tests.support.wire import ArmPort

FIRMWARE = REPO / "firmware"
BUILD = FIRMWARE / "build"
ELF = BUILD / "armpendant.elf"
BRIDGE = BUILD / "simavr_bridge"
HOOKED_ELF = FIRMWARE / "build-test" / "armpendant.elf"  # make TEST_HOOKS=1: emulator tests only
ROBOT = REPO / "kinematics" / "robots" / "thangs5.toml"

_build_lock = threading.Lock()


def make(*targets: str) -> str:
    """Run ``make -C firmware <targets>``; fails the test with make's output.

    A file lock keeps two test sessions on this checkout from building into firmware/build at
    the same time."""
    BUILD.mkdir(exist_ok=True)
    with _build_lock, open(BUILD / ".make.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        r = subprocess.run(
            ["make", "-C", str(FIRMWARE), *targets],
            capture_output=True,
            text=True,
            timeout=300,
        )
    if r.returncode != 0:
        raise AssertionError(f"make {' '.join(targets)} failed:\n{r.stdout[-3000:]}{r.stderr}")
    return r.stdout


def build_emulation() -> tuple[Path, Path]:
    require_tool("avr-gcc", "make", "cc", "/usr/include/simavr/sim_avr.h")
    make("all", "bridge")
    return ELF, BRIDGE


def build_hooked() -> tuple[Path, Path]:
    """The TEST_HOOKS=1 firmware (its ``$W`` hangs the loop) and the bridge to run it."""
    _, bridge = build_emulation()
    make("all", "TEST_HOOKS=1")
    return HOOKED_ELF, bridge


def servos() -> list[Servo]:
    """The six channels' pulse mappings, read from the robot file as the simulated arm reads it."""
    return [ch.servo for ch in load_channels(ROBOT)]


class Emulator:
    """One simavr bridge process. ``.path`` is the pty; pulse widths arrive on its stdout."""

    def __init__(self, elf: Path = ELF, bridge: Path = BRIDGE, eeprom: Path | None = None) -> None:
        self.pins = [s.pin for s in servos()]
        self._stderr = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 - lives with the process
        extra = ["--eeprom", str(eeprom)] if eeprom else []
        self.proc = subprocess.Popen(
            [str(bridge), str(elf), "--pins", ",".join(map(str, self.pins)), *extra],
            stdin=subprocess.PIPE,  # "RESET <cause>" lines: see hw_reset()
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            text=True,
            bufsize=1,
        )
        self._cond = threading.Condition()
        self.path = ""
        self.resets = 0
        self.self_resets: list[int] = []  # sim_ms of each reset the AVR did itself (watchdog)
        self.closes = 0
        self.hw_resets: list[tuple[str, int]] = []  # (cause, sim_ms) of each hw_reset() done
        self.estops_us: list[int] = []  # sim_us at which each `!` byte reached the AVR's UART
        self.wdtcsr: int | None = None  # the AVR's watchdog control register
        self.pulses: dict[int, float] = {}  # pin -> latest width (us) since the last reset
        self.pulse_events = 0
        self.sim_ms = 0  # the latest simulated time the bridge reported
        self.wdt_log: list[tuple[int, int]] = []  # (WDTCSR, sim_ms), every change
        self.pulse_log: list[tuple[int, float, int]] = []  # (pin, us, sim_ms), every PULSE line
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.wait(lambda: self.path, 10, "the bridge's PTY line")

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            parts = line.split()
            with self._cond:
                if parts[:1] in (
                    ["RESET"],
                    ["CLOSE"],
                    ["WDT"],
                    ["PULSE"],
                    ["WDRESET"],
                    ["HWRESET"],
                ):
                    self.sim_ms = int(parts[-1])
                if parts[:1] == ["PTY"]:
                    self.path = parts[1]
                elif parts[:1] == ["WDT"]:
                    self.wdtcsr = int(parts[1], 16)
                    self.wdt_log.append((self.wdtcsr, self.sim_ms))
                elif parts[:1] == ["CLOSE"]:
                    self.closes += 1
                elif parts[:1] == ["RESET"]:
                    self.resets += 1
                    self.pulses.clear()
                elif parts[:1] == ["WDRESET"]:
                    self.self_resets.append(self.sim_ms)
                    self.pulses.clear()
                elif parts[:1] == ["ESTOP"]:
                    self.estops_us.append(int(parts[1]))
                elif parts[:1] == ["HWRESET"]:
                    self.hw_resets.append((parts[1], self.sim_ms))
                    self.pulses.clear()
                elif parts[:1] == ["PULSE"]:
                    self.pulses[int(parts[1])] = float(parts[2])
                    self.pulse_events += 1
                    self.pulse_log.append((int(parts[1]), float(parts[2]), self.sim_ms))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait(self, pred, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        with self._cond:
            while not (result := pred()):
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    self._stderr.seek(0)
                    raise AssertionError(
                        f"timed out waiting for {what}; pulses {self.pulses}, "
                        f"bridge rc {self.proc.poll()}, stderr {self._stderr.read()[-500:]!r}"
                    )
                self._cond.wait(min(left, 0.2))
            return result

    def hw_reset(self, cause: str) -> int:
        """Reset the AVR as ``cause`` would (power-on, reset-pin, brown-out, watchdog: its MCUSR
        flag set); returns the simulated ms of the reset."""
        before = len(self.hw_resets)
        self.control(f"RESET {cause}")
        self.wait(lambda: len(self.hw_resets) > before, 5, f"the {cause} reset")
        return self.hw_resets[before][1]

    def control(self, line: str) -> None:
        """One command line to the bridge's stdin (RESET, AT, PACE: see firmware/sim/bridge.c)."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def send_at(self, us: int, data: bytes) -> None:
        """Put ``data`` on the AVR's UART exactly ``us`` simulated us after the last reset."""
        self.control(f"AT {us} {data.hex()}")

    def snapshot(self) -> dict[int, float]:
        with self._cond:
            return dict(self.pulses)

    def wait_pulses(self, expected: dict[int, float], tol: float = 10.0, timeout: float = 8.0):
        """Until every pin in ``expected`` pulses within ``tol`` us of its value."""

        def ok() -> bool:
            return all(
                pin in self.pulses and abs(self.pulses[pin] - us) <= tol
                for pin, us in expected.items()
            )

        self.wait(ok, timeout, f"pulses {expected}")
        return self.snapshot()

    def mark(self) -> int:
        """A place in the pulse log, for ``pulses_since``."""
        with self._cond:
            return len(self.pulse_log)

    def pulses_since(self, mark: int, pin: int) -> list[tuple[float, int]]:
        """(width us, sim ms) of every pulse ``pin`` was recorded at since ``mark`` (the bridge
        prints a width when it changes: an unchanged pulse adds nothing or sub-us wobble)."""
        with self._cond:
            return [(us, ms) for p, us, ms in self.pulse_log[mark:] if p == pin]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._reader.join(2)
        self._stderr.close()


@contextlib.contextmanager
def running(elf: Path = ELF, bridge: Path = BRIDGE, eeprom: Path | None = None):
    """An Emulator for the duration of a with block (``eeprom``: a file kept across runs)."""
    e = Emulator(elf, bridge, eeprom)
    try:
        yield e
    finally:
        e.stop()


def expected(angles, trims=(0,) * 6) -> dict[int, float]:
    return {s.pin: s.pulse_us(q, t) for s, q, t in zip(servos(), angles, trims, strict=True)}


def frames(port: ArmPort, n: int = 4) -> None:
    """Let at least n servo frames (20 ms each) of simulated time pass: n reports at $R 20."""
    assert port.reply("$R 20") == "ok"
    seen = 0
    while seen < n + 1:
        if port.readline().startswith("<"):
            seen += 1
    assert port.reply("$R 0") == "ok"
