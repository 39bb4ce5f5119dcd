"""Visual servoing's controller (pure, no I/O): the arm's goal corrected from perception's
measured offset of the target from the tip (``perception/servo``) until it is small.

Each measurement taken after the arm settled at the last goal moves the goal by ``gain`` times
the offset (at most ``max_step_m``, at most ``max_total_m`` from where it started) plus what
the vehicle moved since the frame (the feed-forward, from the DVL). ``confirm`` measurements in
a row under ``done_m``: close. Frames taken while the arm was still moving show where it was,
not where it is going, and are skipped (the camera's latency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ServoStep:
    goal_m: tuple[float, float, float]  # arm_mount
    move: bool  # go to goal_m, then call ``settled``
    done: bool  # close now
    detail: str


class ServoController:
    def __init__(
        self,
        goal_m: tuple[float, float, float] | np.ndarray,
        gain: float = 0.8,
        done_m: float = 0.005,
        confirm: int = 2,
        max_moves: int = 8,
        max_step_m: float = 0.04,
        max_total_m: float = 0.08,
    ) -> None:
        self.start = np.asarray(goal_m, float).copy()
        self.goal = self.start.copy()
        self.gain, self.done_m, self.confirm = gain, done_m, confirm
        self.max_moves, self.max_step_m, self.max_total_m = max_moves, max_step_m, max_total_m
        self.moves = self.good = 0
        self.after_s = -math.inf  # measurements before this show the arm before the last move
        self.last_m: float | None = None

    def settled(self, t_s: float) -> None:
        """The arm reached the last goal at ``t_s``: frames taken after it show it there."""
        self.after_s = t_s

    def _step(self, move: bool, done: bool, detail: str) -> ServoStep:
        return ServoStep(tuple(float(v) for v in self.goal), move, done, detail)  # type: ignore[arg-type]

    def update(
        self,
        t_s: float,
        offset_m: tuple[float, float] | None,
        feedforward_m: tuple[float, float] = (0.0, 0.0),
    ) -> ServoStep:
        """One measurement taken at ``t_s`` (target minus tip, arm_mount x, y; None: the tip
        was not found)."""
        if t_s <= self.after_s:
            return self._step(False, False, "stale")
        if offset_m is None:
            return self._step(False, False, "no measurement")
        off = np.asarray(offset_m, float)
        err = float(np.hypot(*off))
        self.last_m = err
        if err < self.done_m:
            self.good += 1
            if self.good >= self.confirm:
                return self._step(False, True, f"{err * 1e3:.1f} mm off: close")
            return self._step(False, False, f"{err * 1e3:.1f} mm off: confirming")
        self.good = 0
        if self.moves >= self.max_moves:
            return self._step(False, True, f"still {err * 1e3:.1f} mm off after {self.moves} moves")
        step = self.gain * off + np.asarray(feedforward_m, float)
        n = float(np.hypot(*step))
        if n > self.max_step_m:
            step *= self.max_step_m / n
        goal = self.goal[:2] + step
        total = goal - self.start[:2]
        if float(np.hypot(*total)) > self.max_total_m:
            goal = self.start[:2] + total * self.max_total_m / float(np.hypot(*total))
        self.goal[:2] = goal
        self.moves += 1
        self.after_s = math.inf  # until the arm got there (``settled``)
        return self._step(True, False, f"{err * 1e3:.1f} mm off: move {self.moves}")
