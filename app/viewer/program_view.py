"""A program's path drawn in the 3D view (red where unreachable, past a joint limit or in a
keep-out zone), with a scrubber that previews any point of it on the ghost arm before it runs."""

from __future__ import annotations

import logging
import time

import numpy as np

from .geometry import MM
from .path import Move, PathPreview, plan_path

log = logging.getLogger(__name__)

NONE = "(none)"
OK_RGB = np.array([40, 200, 120], dtype=np.uint8)
BAD_RGB = np.array([235, 50, 50], dtype=np.uint8)
POLL_S = 2.0


def program_moves(program, positions: dict) -> tuple[list[Move], list[str]]:
    """Where a stored program's steps take the arm, as Moves (each step type says where, in
    ``app/server/steps.py``); problems for missing positions."""
    moves, problems = [], []
    for n, step in enumerate(program.steps, 1):
        for target in step.preview(n, positions):
            if isinstance(target, str):
                problems.append(target)
            else:
                moves.append(Move(target.kind, target.joints, target.label))
    return moves, problems


class ProgramView:
    def __init__(self, twin) -> None:
        self.twin = twin
        self.preview: PathPreview | None = None
        self._signature = None
        self._last_poll = 0.0
        self._ids: dict[str, int] = {}
        gui = twin.server.gui
        with gui.add_folder("Program path", expand_by_default=True):
            self.select = gui.add_dropdown("Program", options=[NONE], initial_value=NONE)
            self.info = gui.add_markdown("Pick a program to draw its path.")
            self.scrub = gui.add_slider("Preview", min=0, max=1, step=1, initial_value=0)
            self.clear = gui.add_button("Clear preview")
        self.line = None
        self.select.on_update(lambda ev: self._draw())
        self.scrub.on_update(self._on_scrub)
        self.clear.on_click(lambda ev: self._clear_preview())

    def poll(self) -> None:
        """Called by the twin's update thread: follow programs and positions as they change."""
        now = time.monotonic()
        if now - self._last_poll < POLL_S:
            return
        self._last_poll = now
        store = self.twin.store
        revision = store.revision()  # one small query: a program can have 100,000 steps
        if revision == self._signature:
            return
        self._ids = {f"{pid}: {name}": pid for pid, name in store.program_names()}
        options = [NONE, *self._ids]
        if list(self.select.options) != options:
            current = self.select.value
            self.select.options = options
            if current in options:
                self.select.value = current
        self._signature = revision
        self._draw()

    def _draw(self) -> None:
        pid = self._ids.get(self.select.value)
        if pid is None:
            self._remove_line()
            self.preview = None
            self.info.content = "Pick a program to draw its path."
            return
        store = self.twin.store
        program = store.get_program(pid)
        positions = {p.id: p for p in store.list_positions()}
        moves, problems = program_moves(program, positions)
        guard = getattr(self.twin.controller, "guard", None)  # keep-out: marked red too
        self.preview = plan_path(self.twin.robot, self.twin.current_joints(), moves, guard=guard)
        problems += self.preview.problems
        segs, ok = self.preview.segments()
        colors = np.where(ok[:, None, None], OK_RGB, BAD_RGB).repeat(2, axis=1)
        self._remove_line()
        if len(segs):
            self.line = self.twin.server.scene.add_line_segments(
                "/program_path",
                points=(segs * MM).astype(np.float32),
                colors=colors,
                thickness=4.0,
                thickness_units="screen",
            )
        n = len(self.preview.q)
        self.scrub.max = max(n - 1, 1)
        self.scrub.value = 0
        if problems:
            self.info.content = "**Problems:**  \n" + "  \n".join(f"- {p}" for p in problems)
        else:
            self.info.content = f"{len(moves)} moves, all reachable and within limits."

    def _remove_line(self) -> None:
        if self.line is not None:
            self.line.remove()
            self.line = None

    def _on_scrub(self, event) -> None:
        if event.client is None or self.preview is None:
            return
        i = int(np.clip(self.scrub.value, 0, len(self.preview.q) - 1))
        self.twin.show_ghost(self.preview.q[i], "scrub")

    def _clear_preview(self) -> None:
        if self.twin.ghost_source in ("scrub", "gizmo"):
            self.twin.hide_ghost()
