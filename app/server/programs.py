"""Replays a taught program through the MotionController: run, pause, resume, step, stop.

One program runs at a time, as an asyncio task in the server's event loop, with the
``client_id`` of the client that started it (so a takeover by another client makes the next
motion command fail and the program end). Pausing stops the arm at once; the interrupted step
runs again from its start on resume (moves and gripper steps are idempotent; a wait restarts).
A pause is an event of the program, never its failure: a step the pause's stop cut short
(a move refused because its plan went stale, a gripper step halted) is not an error.
Program moves do not apply a position's stored gripper angle: the program's gripper steps
decide the gripper, so a taught "open" never drops a part the program has just gripped.

``progress()`` is what the controller publishes as ``state["program"]``; listeners get a
``program_done`` event (result done / stopped / failed) when a run ends.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from app.listeners import Listeners
from app.server.errors import Refusal
from app.server.steps import Step, linear_target
from app.server.store import Position, Program, Store

__all__ = ["ProgramRunner", "linear_target"]

if TYPE_CHECKING:
    from app.server.controller import ProgramPort

log = logging.getLogger(__name__)

MOVE_TIMEOUT_S = 120.0
STOP_GRACE_S = 5.0
GRIPPER_TOL_DEG = 1.0
POLL_S = 0.02
GRIPPER_STALL_S = 0.3


@dataclass
class _Run:
    program: Program
    positions: dict[int, Position]
    loops: int
    client_id: str
    index: int = 0
    loop: int = 1
    paused: bool = False
    single: bool = False
    stopping: bool = False
    aborted: str | None = None  # why the controller ended the run (E-stop, link lost)
    interrupts: int = 0
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    started: float = field(default_factory=time.time)


class ProgramRunner:
    """``controller``: the controller's ``ProgramPort`` (its moves are the program's; the
    safety core refuses manual motion while a run is on)."""

    def __init__(self, controller: ProgramPort, store: Store) -> None:
        self.controller = controller
        self.store = store
        self._run: _Run | None = None
        self._task: asyncio.Task | None = None
        self._listeners: Listeners[dict] = Listeners("program")
        self.last: dict[str, Any] | None = None

    @property
    def robot(self) -> Any:
        return self.controller.robot  # the bring-up may narrow it

    # --- what the controller and the API read ---------------------------------------------

    def progress(self) -> dict[str, Any] | None:
        run = self._run
        if run is None:
            return None
        return {
            "id": run.program.id,
            "name": run.program.name,
            "state": "paused" if run.paused else "running",
            "step": run.index + 1,
            "steps": len(run.program.steps),
            "loop": run.loop,
            "loops": run.loops,
            "started": run.started,  # which run this is (the page's end mark is per run)
        }

    def status(self) -> dict[str, Any]:
        return {"program": self.progress(), "last": self.last}

    @property
    def active(self) -> bool:
        return self._run is not None

    def add_listener(self, cb: Callable[[dict], Any]) -> Callable[[], None]:
        return self._listeners.add(cb)

    # --- commands -------------------------------------------------------------------------

    async def run(
        self, program_id: int, *, loops: int | None = None, client_id: str, paused: bool = False
    ) -> dict[str, Any]:
        """Start a program from step 1; ``paused`` starts it paused (for single-stepping)."""
        if self._run is not None:
            raise Refusal(
                "busy",
                f"program {self._run.program.name!r} is running; stop it "
                "first (POST /program/stop)",
                {"running": self.progress()},
            )
        self.controller.program_check()
        program, positions = await asyncio.to_thread(self._load, program_id)
        if self._run is not None:  # another run started while this one was loading
            running = {"running": self.progress()}
            raise Refusal("busy", "another program was started meanwhile", running)
        self.controller.program_begin()  # from here the core refuses manual motion
        run = _Run(program, positions, program.loops if loops is None else loops, client_id)
        run.paused = paused
        self._run = run
        self._task = asyncio.get_running_loop().create_task(self._main(run))
        return self.progress()

    def _load(self, program_id: int) -> tuple[Program, dict[int, Position]]:
        """The program and the positions its moves use (a worker thread: a program can have
        100,000 steps, and the store may be busy with an import)."""
        program = self.store.get_program(program_id)
        if not program.steps:
            raise Refusal(
                "validation", f"program {program.name!r} has no steps; add at least one", status=422
            )
        used = self.store.program_position_ids(program.id)
        positions = {p.id: p for p in self.store.list_positions() if p.id in used}
        return program, positions

    def _require_run(self) -> _Run:
        if self._run is None:
            raise Refusal(
                "no_program",
                "no program is running; start one with POST /programs/{id}/run",
                {"actions": ["POST /programs/{id}/run"]},
            )
        return self._run

    async def pause(self, client_id: str | None = None) -> dict[str, Any]:
        run = self._require_run()
        if not run.paused:
            run.paused = True
            await self._interrupt(run)
        return self.progress()

    async def resume(self, client_id: str | None = None) -> dict[str, Any]:
        run = self._require_run()
        run.single = False
        run.paused = False
        run.wake.set()
        return self.progress()

    async def step(self, client_id: str | None = None) -> dict[str, Any]:
        """Run the current step (paused) or finish the current one (running), then pause."""
        run = self._require_run()
        run.single = True
        if run.paused:
            run.paused = False
            run.wake.set()
        return self.progress()

    async def stop(self, client_id: str | None = None) -> dict[str, Any] | None:
        run = self._run
        if run is None:
            return self.last
        run.stopping = True
        await self._interrupt(run)
        task = self._task
        if task is not None and not task.done():
            try:
                await asyncio.wait_for(asyncio.shield(task), STOP_GRACE_S)
            except (TimeoutError, asyncio.CancelledError):
                task.cancel()
                with contextlib.suppress(BaseException):
                    await task
        return self.last

    def abort(self, why: str) -> None:
        """End the run now, from the controller (E-stop latched, link lost): synchronous,
        because the controller has already halted the arm; the task sees it at its next
        await and records ``stopped`` with ``why``."""
        run = self._run
        if run is None:
            return
        run.stopping = True
        run.aborted = why
        run.interrupts += 1
        run.wake.set()

    async def close(self) -> None:
        await self.stop()

    # --- the task -------------------------------------------------------------------------

    async def _interrupt(self, run: _Run) -> None:
        run.interrupts += 1
        run.wake.set()
        with contextlib.suppress(Exception):
            await self.controller.stop(run.client_id)

    async def _main(self, run: _Run) -> None:
        result, message = "done", None
        try:
            while (run.loops == 0 or run.loop <= run.loops) and not run.stopping:
                loop_start = time.monotonic()
                while run.index < len(run.program.steps) and not run.stopping:
                    await asyncio.sleep(0)  # a run of instant steps must not hog the loop
                    if run.paused:
                        run.wake.clear()
                        await run.wake.wait()
                        # the pause's stop is through before the step runs again
                        await self.controller.wait_idle(STOP_GRACE_S)
                        continue
                    before, cut = run.interrupts, None
                    try:
                        await self._execute(run, run.program.steps[run.index])
                    except Exception as exc:
                        if run.interrupts == before or run.stopping:
                            raise
                        # the pause stopped the arm under the step: its refusal (a plan
                        # made stale, a move refused while the stop was under way) is the
                        # pause's doing, not the program's failure
                        cut = getattr(exc, "message", None) or str(exc)
                    if run.interrupts != before:  # paused or stopped mid-step
                        if not run.stopping:
                            self._paused_in_step(run, cut)
                        continue  # run it again on resume
                    run.index += 1
                    if run.single:
                        run.single = False
                        run.paused = True
                if run.index >= len(run.program.steps):
                    run.index = 0
                    run.loop += 1
                    # an endless program of instant steps: pace it instead of spinning
                    await asyncio.sleep(max(0.0, POLL_S - (time.monotonic() - loop_start)))
            if run.stopping:
                result, message = "stopped", run.aborted
        except asyncio.CancelledError:
            result, message = "stopped", "cancelled"
            raise
        except Exception as exc:  # a refusal from the controller, the link going down...
            if run.aborted is not None:  # the step failed because the controller ended the run
                result, message = "stopped", run.aborted
            else:
                result = "failed"
                code = getattr(exc, "code", type(exc).__name__)
                message = f"step {run.index + 1}: {code}: {getattr(exc, 'message', str(exc))}"
                log.info("program %s failed: %s", run.program.name, message)
        finally:
            self._finish(run, result, message)

    def _paused_in_step(self, run: _Run, cut: str | None) -> None:
        """A pause landed inside a step: the step runs again from its start on resume."""
        n = run.index + 1
        text = f"program {run.program.name!r} paused in step {n}: it runs again on resume"
        event = {"type": "event", "event": "program_paused", "message": text, "step": n}
        self._listeners.notify({**event, "cut": cut, "started": run.started})

    def _finish(self, run: _Run, result: str, message: str | None) -> None:
        n = len(run.program.steps)
        step, loop = (n, run.loop - 1) if result == "done" else (run.index + 1, run.loop)
        self.last = {
            "id": run.program.id,
            "name": run.program.name,
            "result": result,
            "message": message,
            "step": step,
            "steps": n,
            "loop": loop,
            "loops": run.loops,
            "started": run.started,
            "finished": time.time(),
        }
        self._run = None
        self._task = None
        self.controller.program_end()
        text = f"program {run.program.name!r} {result}" + (f": {message}" if message else "")
        event = {
            "type": "event",
            "event": "program_done",
            "message": text,
            "result": dict(self.last),
        }
        self._listeners.notify(event)

    async def _execute(self, run: _Run, step: Step) -> None:
        """One step, as its type runs it (``app/server/steps.py``)."""
        await step.run(_StepRun(self, run))

    async def _wait(self, run: _Run, seconds: float) -> None:
        """Sleep, but wake at once for pause/stop and notice an E-stop within a tick."""
        end = time.monotonic() + seconds
        run.wake.clear()
        while (left := end - time.monotonic()) > 0 and not run.wake.is_set():
            self._check_estop()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(run.wake.wait(), min(left, POLL_S))

    def _check_estop(self) -> None:
        if self.controller.estop_latched:
            raise Refusal("estop_latched", "E-stop pressed during the program")

    async def _wait_idle(self) -> None:
        done = await self.controller.wait_idle(MOVE_TIMEOUT_S)
        self._check_estop()
        if done is False:
            raise Refusal("timeout", f"the move did not end within {MOVE_TIMEOUT_S:g} s")

    async def _wait_gripper(self, run: _Run, angle: float) -> None:
        """Until the arm reports the gripper there (the next move must not start early).

        A halt on the arm side (e.g. the jog-stream deadman that ends a streamed move also
        stops the gripper channel) can leave it short of the target: then it is re-sent.
        """
        percent = float(self.controller.speed_percent)
        speed = self.robot.gripper.max_speed_dps * percent / 100
        travel = abs(self._gripper_now(angle) - angle)
        deadline = time.monotonic() + 2.0 + 2.0 * travel / max(speed, 1.0)
        before = run.interrupts
        last, last_change, resent = None, time.monotonic(), 0
        while time.monotonic() < deadline and run.interrupts == before:
            self._check_estop()
            now = self._gripper_now(angle)
            if abs(now - angle) <= GRIPPER_TOL_DEG:
                return
            if last is None or abs(now - last) > 0.05:
                last, last_change = now, time.monotonic()
            elif time.monotonic() - last_change > GRIPPER_STALL_S and resent < 3:
                resent += 1
                last_change = time.monotonic()
                await self.controller.set_gripper(angle, run.client_id)
            await asyncio.sleep(POLL_S)

    def _gripper_now(self, default: float) -> float:
        return float(self.controller.gripper)


class _StepRun:
    """What a step runs with (``steps.RunContext``): the run's controller, client, positions
    and the runner's waits."""

    def __init__(self, runner: ProgramRunner, run: _Run) -> None:
        self._runner, self._run = runner, run
        self.controller, self.robot = runner.controller, runner.robot
        self.client_id, self.positions = run.client_id, run.positions

    async def wait(self, seconds: float) -> None:
        await self._runner._wait(self._run, seconds)

    async def wait_idle(self) -> None:
        await self._runner._wait_idle()

    async def wait_gripper(self, angle: float) -> None:
        await self._runner._wait_gripper(self._run, angle)

    def interrupted(self) -> bool:
        return self._run.stopping or self._run.paused
