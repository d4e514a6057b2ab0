"""The mutation check of the safety core (issue 22): plausible faults are injected into
``app/server/safety_core.py`` one at a time, and the core's tests (the unit tests and the
seeded property tests' plain driver) must fail on every one.

Each mutant is compiled in place of the module in this interpreter (the file on disk is
never changed), the tests that import it are imported again, and the core's unit tests and
3,000 seeded property sequences run against it; the first failure catches the fault.
Usage: ``python tests/mutation_core.py`` (one line a fault; exits 1 if a fault survived);
``tests/server/test_mutation_core.py`` runs it in the test command (scripts/test.sh).
"""

from __future__ import annotations

import importlib
import sys
import time
import types
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CORE = REPO / "app" / "server" / "safety_core.py"
SEQUENCES = 3000  # of the plain driver, seeded: the same every run

# (what the fault is, the text it replaces, its replacement): each text occurs exactly once
FAULTS = [
    (
        "a latched E-stop no longer refuses motion",
        "if self.estop_latched:\n            return [\n                Refuse(\n"
        '                    "estop_latched",\n                    "E-stop is latched: POST',
        "if False:\n            return [\n                Refuse(\n"
        '                    "estop_latched",\n                    "E-stop is latched: POST',
    ),
    (
        "an unconfirmed pose no longer refuses motion",
        "        if not self.confirmed:\n            return [\n                Refuse(\n"
        '                    "not_confirmed",\n                    "the power-up pose',
        "        if False:\n            return [\n                Refuse(\n"
        '                    "not_confirmed",\n                    "the power-up pose',
    ),
    (
        "control ownership forgotten",
        "if client_id is not None and client_id != self.owner:",
        "if False:",
    ),
    (
        "the deadman comparison swapped",
        "if now - m.last_heartbeat >= self.config.deadman_s:",
        "if now - m.last_heartbeat < self.config.deadman_s:",
    ),
    ("the joint limits not checked before a setpoint", "bad = self._limits(q)", "bad = []"),
    (
        "the keep-out zone not checked before a setpoint",
        "why = self._keepout(self.q, q)",
        "why = None",
    ),
    (
        "a press during the reset is lost",
        "if self.estop_presses != self._reset_presses:",
        "if False:",
    ),
    (
        "the reconnect's settings go onto servos powered at a guess",
        'if not self.confirmed and self.arm_state != "Limp":',
        "if False:",
    ),
    (
        "a setting allowed while the arm moves",
        "if self.motion is not None or self.halts or self.planning or self.program_active:\n"
        '                return Refuse("busy"',
        'if self.planning:\n                return Refuse("busy"',
    ),
    (
        "the E-stop does not drop the motion",
        "        self._drop_motion()\n        self.estop_latched = True\n",
        "        self.estop_latched = True\n",
    ),
    ("a stale plan runs", "if ticket is not None and self.stale(ticket):", "if False:"),
    ("the stop does not win", "if self.halts:  # the stop wins", "if False:  # the stop wins"),
    (
        "a link loss keeps the motion and the confirm",
        "        had = self._drop_motion()\n        self.confirmed = False\n"
        "        self.arm_angles = None",
        "        had = False\n        self.arm_angles = None",
    ),
]

CORE_MODULE = "app.server.safety_core"
DEPENDENTS = ["tests.support.safety_core", "tests.server.test_safety_core",
              "tests.server.test_safety_props"]  # fmt: skip


def load_core(source: str) -> None:
    """``source`` becomes ``app.server.safety_core`` in this interpreter, and the tests that
    import it are imported again against it (the file on disk is never changed)."""
    import app.server

    mod = types.ModuleType(CORE_MODULE)
    mod.__file__, mod.__package__ = str(CORE), "app.server"
    sys.modules[CORE_MODULE] = mod
    exec(compile(source, str(CORE), "exec"), mod.__dict__)
    app.server.safety_core = mod
    for name in DEPENDENTS:
        if name in sys.modules:
            importlib.reload(sys.modules[name])
        else:
            importlib.import_module(name)


def mutate(source: str, old: str, new: str) -> str:
    n = source.count(old)
    if n != 1:
        raise SystemExit(f"fault text found {n} times (the core changed?): {old!r}")
    return source.replace(old, new)


def first_failure(sequences: int) -> str | None:
    """The core's unit tests, then ``sequences`` seeded sequences of the property machine's
    plain driver: the first failure, or None if all pass."""
    unit = sys.modules["tests.server.test_safety_core"]
    props = sys.modules["tests.server.test_safety_props"]
    for name, fn in vars(unit).items():
        if name.startswith("test_") and callable(fn):
            try:
                fn()
            except Exception as exc:  # an assertion, or the mutant breaking a call
                return f"{name}: {type(exc).__name__}: {str(exc)[:120]}"
    for i in range(sequences):
        try:
            props._plain_sequence(props.SEED + i, props.PLAIN_STEPS)
        except Exception as exc:
            return f"property sequence {i}: {str(exc).splitlines()[0][-160:]}"
    return None


def main() -> int:
    sys.path.insert(0, str(REPO))
    source = CORE.read_text()
    t0 = time.perf_counter()
    load_core(source)
    failed = first_failure(SEQUENCES)
    if failed is not None:
        print(f"the unmutated core fails its tests: {failed}")
        return 2
    print(f"unmutated core: its tests pass ({time.perf_counter() - t0:.1f} s)")
    survived = []
    for what, old, new in FAULTS:
        t0 = time.perf_counter()
        load_core(mutate(source, old, new))
        failed = first_failure(SEQUENCES)
        took = f"{time.perf_counter() - t0:.1f} s"
        print(f"caught   {what} ({took}): {failed}" if failed else f"SURVIVED {what} ({took})")
        if failed is None:
            survived.append(what)
    load_core(source)
    print(f"{len(FAULTS) - len(survived)} of {len(FAULTS)} injected faults caught")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
