"""The paper's lab experiments, run through the bus against a live manipulator.

A :class:`Rig` drives the manipulator with its commands, stands in for the vehicle (it publishes
``vehicle/telemetry`` at a fixed depth) and records where the tip really went: ``sim/arm/truth``
in simulation (the paper's stereo cameras), or the model's own estimate from the measured
pressures with a real arm and no cameras on the bus.

- :func:`fig8` follows the Fig. 8 line (32 mm/s) or arc (45 mm/s) and measures each tracked
  point's distance to the planned path (the paper: < 6.6 mm for the line);
- :func:`fig6` visits targets 0-100 mm from the arm's axis in several directions and measures
  the settled tip's distance to each target (the paper: 2.7-13.4 mm).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from shared.bus import Bus, CommandRejected
from shared.kinematics import reachable
from shared.kinematics.trajectory import (
    PAPER_ARC_END_M,
    PAPER_ARC_SPEED_M_S,
    PAPER_ARC_START_M,
    PAPER_LINE_END_M,
    PAPER_LINE_SPEED_M_S,
    PAPER_LINE_START_M,
    SPACING_M,
    arc_points,
    line_points,
)
from shared.messages import ArmGoto, ArmState, ArmTrajectory, ArmTruth, VehicleTelemetry
from shared.topics import topic

STATE = topic("manipulator/state")
TRUTH = topic("sim/arm/truth")
TELEMETRY = topic("vehicle/telemetry")
GOTO = topic("manipulator/cmd/goto")
TRAJECTORY = topic("manipulator/cmd/trajectory")

PAPER = {"fig8-line": 6.6, "fig8-arc": None}  # mm: the paper's bound on the tracking error
LINK_RETRY_S = 60.0  # wall s: how long in all the demo waits out driver link outages


@dataclass
class Sample:
    stamp_ns: int
    tip_m: np.ndarray
    backbone_m: np.ndarray


@dataclass
class Rig:
    bus: Bus
    depth_m: float = 0.0
    clock_speed: float = 1.0  # sim clock speed: wall timeouts are sim durations / this
    truth: bool = True  # False: the model's estimate stands in for the true tip
    state: ArmState | None = None
    samples: list[Sample] = field(default_factory=list)
    link_drops: int = 0  # steps refused for the driver link and done again
    link_retry_s: float = LINK_RETRY_S
    link_wait_s: float = 0.0  # wall time spent waiting for the link to come back, in all
    _recording: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _stop: threading.Event = field(default_factory=threading.Event)

    def start(self) -> None:
        self.bus.subscribe(STATE, self._on_state)
        if self.truth:
            self.bus.subscribe(TRUTH, self._on_truth)
        threading.Thread(target=self._publish_depth, daemon=True).start()

    def close(self) -> None:
        self._stop.set()

    def _publish_depth(self) -> None:
        period = min(0.05, 0.1 / self.clock_speed)  # the depth well under 1 s (sim) old
        while not self._stop.wait(period):
            self.bus.publish(TELEMETRY, VehicleTelemetry(depth_m=self.depth_m, link="connected"))

    def _on_state(self, msg: ArmState) -> None:
        self.state = msg
        if not self.truth and msg.tip_estimate_m:
            self._add(Sample(msg.stamp_ns, np.array(msg.tip_estimate_m), np.array(msg.backbone_m)))

    def _on_truth(self, msg: ArmTruth) -> None:
        self._add(Sample(msg.stamp_ns, np.array(msg.tip_m), np.array(msg.backbone_m)))

    def _add(self, s: Sample) -> None:
        with self._lock:
            self.samples.append(s)
            if len(self.samples) > 20000 and not self._recording:
                del self.samples[:10000]

    def wait_ready(self, timeout_s: float, after_ns: int | None = None) -> ArmState:
        """The first state that allows motion (published after ``after_ns`` when given)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            s = self.state
            fresh = s is not None and (after_ns is None or s.stamp_ns > after_ns)
            if fresh and s.motion_allowed and (self.samples or not self.truth):
                return s
            time.sleep(0.01)
        why = self.state.refuse_reason if self.state else "no manipulator/state received"
        raise TimeoutError(f"manipulator not ready after {timeout_s:g} s: {why}")

    def _timeout(self, sim_s: float) -> float:
        return sim_s / self.clock_speed * 1.5 + 10.0

    def link_dropped(self, exc: CommandRejected) -> bool:
        """True (and the link back) if ``exc`` was the driver link going down: on an overloaded
        machine a stalled process starves the read-backs or trips the driver's watchdog, which
        vents the arm; the step is then done again. The retries are bounded in time, not in
        number: a step refused again and again during one outage waits for a state published
        after each refusal (a state from before it may still allow motion), and the outages
        may take ``link_retry_s`` of wall time in all."""
        if "driver link" not in exc.reason:
            return False
        left = self.link_retry_s - self.link_wait_s
        if left <= 0:
            return False
        refused_ns = self.state.stamp_ns if self.state is not None else None
        start = time.monotonic()
        try:
            self.wait_ready(left, after_ns=refused_ns)
        except TimeoutError:
            return False
        finally:
            self.link_wait_s += time.monotonic() - start
        self.link_drops += 1
        return True

    def goto(self, point_m, speed_m_s: float) -> None:
        while True:
            here = np.array(self.state.setpoint_m) if self.state and self.state.setpoint_m else 0.0
            dist = float(np.linalg.norm(np.asarray(point_m) - here)) + 0.3
            req = ArmGoto(point_m=list(map(float, point_m)), speed_m_s=speed_m_s, wait=True)
            try:
                self.bus.request(GOTO, req, timeout=self._timeout(dist / speed_m_s + 3))
                return
            except CommandRejected as exc:
                if not self.link_dropped(exc):
                    raise

    def track(self, req: ArmTrajectory, duration_s: float) -> list[Sample]:
        """Follow a trajectory (``wait=True``); the tip samples stamped from the request to the
        arrival reply (waiting for samples still on their way)."""
        with self._lock:
            start_ns = self.samples[-1].stamp_ns if self.samples else 0
            self._recording = True
        try:
            reply = self.bus.request(TRAJECTORY, req, timeout=self._timeout(duration_s + 3))
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                with self._lock:
                    if self.samples and self.samples[-1].stamp_ns >= reply.stamp_ns:
                        break
                time.sleep(0.01)
            with self._lock:
                got = [x for x in self.samples if start_ns < x.stamp_ns <= reply.stamp_ns]
        finally:
            self._recording = False
        return sorted(got, key=lambda x: x.stamp_ns)

    def settled_tip(self, n: int = 10, timeout_s: float = 10.0) -> np.ndarray:
        """Mean tip over the next ``n`` samples."""
        with self._lock:
            start = len(self.samples)
            self._recording = True
        deadline = time.monotonic() + timeout_s
        try:
            while len(self.samples) < start + n:
                if time.monotonic() > deadline:
                    raise TimeoutError("no tip samples (is sim.arm running?)")
                time.sleep(0.01)
            with self._lock:
                return np.mean([s.tip_m for s in self.samples[start : start + n]], axis=0)
        finally:
            self._recording = False


def distance_to_path(points_m: np.ndarray, path_m: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (N, 3) to the polyline ``path_m`` (M, 3)."""
    p = np.asarray(points_m, float)[:, None, :]
    a, b = path_m[:-1][None], path_m[1:][None]
    ab = b - a
    u = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-18), 0.0, 1.0)
    return np.min(np.linalg.norm(a + u[..., None] * ab - p, axis=-1), axis=1)


@dataclass
class Result:
    experiment: str
    errors_m: np.ndarray
    planned_m: np.ndarray
    tracked: list[Sample]
    targets_m: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        e = self.errors_m * 1e3
        return {"experiment": self.experiment, "points": int(e.size),
                "max_error_mm": round(float(e.max()), 2), "mean_error_mm": round(float(e.mean()), 2),
                "paper_max_error_mm": PAPER.get(self.experiment, 13.4), **self.extra}  # fmt: skip


def fig8(rig: Rig, kind: str) -> Result:
    """The Fig. 8 line or arc: approach the start, follow the path, measure the deviation."""
    if kind == "line":
        start, end, speed = PAPER_LINE_START_M, PAPER_LINE_END_M, PAPER_LINE_SPEED_M_S
        planned = line_points(start, end, SPACING_M)
    else:
        start, end, speed = PAPER_ARC_START_M, PAPER_ARC_END_M, PAPER_ARC_SPEED_M_S
        planned = arc_points(start, end, SPACING_M)
    length = float(np.sum(np.linalg.norm(np.diff(planned, axis=0), axis=1)))
    req = ArmTrajectory(kind=kind, points_m=[list(start), list(end)], speed_m_s=speed, wait=True)
    while True:
        rig.goto(start, 0.04)
        t0 = time.monotonic()
        try:
            tracked = rig.track(req, length / speed)
            break
        except CommandRejected as exc:
            if not rig.link_dropped(exc):
                raise
    wall = time.monotonic() - t0
    if len(tracked) < 10:
        raise RuntimeError(f"only {len(tracked)} tip samples recorded along the {kind}")
    errors = distance_to_path(np.array([s.tip_m for s in tracked]), planned)
    sim_s = (tracked[-1].stamp_ns - tracked[0].stamp_ns) / 1e9
    return Result(f"fig8-{kind}", errors, planned, tracked, extra={
        "speed_mm_s": speed * 1e3, "path_length_mm": round(length * 1e3, 1),
        "planned_duration_s": round(length / speed, 2), "duration_s": round(sim_s, 2),
        "wall_s": round(wall, 2)})  # fmt: skip


def fig6(
    rig: Rig,
    directions: int = 6,
    z_m: float = -0.28,
    step_m: float = 0.01,
    max_m: float = 0.1,
    speed_m_s: float = 0.05,
) -> Result:
    """Location error at 0..100 mm from the axis in ``directions`` directions (like Fig. 6)."""
    centre = np.array([0.0, 0.0, z_m])
    dists = np.arange(0.0, max_m + 1e-9, step_m)
    rows, targets, errors, skipped = [], [], [], []
    for k in range(directions):
        phi = 2 * math.pi * k / directions
        rig.goto(centre, speed_m_s)
        for d in dists:
            if d == 0 and k > 0:
                continue
            target = np.array([d * math.cos(phi), d * math.sin(phi), z_m])
            if not reachable(target):
                skipped.append(target.tolist())
                continue
            rig.goto(target, speed_m_s)
            err = float(np.linalg.norm(rig.settled_tip() - target))
            rows.append((float(d), math.degrees(phi), err))
            targets.append(target)
            errors.append(err)
    table = np.array(rows)
    by_d = []
    for d in dists:
        at_d = table[table[:, 0] == d, 2] * 1e3
        if at_d.size:
            by_d.append({"d_mm": round(d * 1e3), "mean_error_mm": round(float(at_d.mean()), 2),
                         "max_error_mm": round(float(at_d.max()), 2)})  # fmt: skip
    return Result("fig6", np.array(errors), np.array(targets), [], np.array(targets), extra={
        "z_mm": z_m * 1e3, "directions": directions, "by_distance": by_d,
        "rows": [{"d_mm": round(d * 1e3), "phi_deg": round(p, 1), "error_mm": round(e * 1e3, 2)}
                 for d, p, e in rows],
        "unreachable": skipped, "paper_range_mm": [2.7, 13.4]})  # fmt: skip
