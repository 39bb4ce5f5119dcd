"""What ``seapick dive`` watches on the bus while the stack runs: the sequencer's summary,
state and events, the sim clock (for the achieved speed), the logger's file, whether the
simulated parts kept pace (health figures, frame rates in sim time), and the world's truth
(``sim/world/state``: the dive CLI is a tool and may read it, the sequencer may not) for
``animals_in_area`` and ``yield``."""

from __future__ import annotations

import json
import os
import threading
import time
from typing import Any

from services.sequencer.search import Area
from shared.bus import Bus
from shared.messages import MissionSummary, WorldState, encode
from shared.topics import CLOCK, HEALTH, topic


def animals_in_area(world: WorldState | None, areas: list[dict[str, Any]]) -> int | None:
    """How many of the world's animals lay on the seabed in the searched areas when the dive
    began (None without the world's state)."""
    if world is None:
        return None
    rects = [
        Area(a["length_m"], a["width_m"], tuple(a["center_ned_m"]), a.get("heading_rad", 0.0))
        for a in areas
    ]
    return sum(
        1
        for a in world.animals
        if a.place == "seabed" and any(r.contains(a.north_m, a.east_m) for r in rects)
    )


class DiveWatch:
    def __init__(self, session: Any, vehicle: str, progress: bool = True) -> None:
        self.bus = Bus(session, vehicle, "seapick-dive", owns_session=False)
        self.progress = progress
        self.summary: MissionSummary | None = None
        self.log_path: str | None = None
        self._lock = threading.Lock()
        self._tick: tuple[int, float] | None = None  # (sim ns, wall monotonic) of the last clock
        self._start: tuple[int, float] | None = None
        self._end: tuple[int, float] | None = None
        self._frozen = False
        self.frames: dict[str, int] = {
            "camera/top/image": 0,
            "camera/side/image": 0,
            "perception/targets": 0,
        }
        self.health: dict[str, dict[str, float]] = {}
        self.world: WorldState | None = None  # the world's first state: the animals at the start
        self._state = ""
        b = self.bus
        b.subscribe(CLOCK, self._on_clock)
        b.subscribe(topic("sequencer/summary"), self._on_summary)
        b.subscribe(topic("sequencer/state"), self._on_state)
        b.subscribe(topic("sequencer/event"), self._on_event)
        b.subscribe(topic("logger/status"), self._on_logger)
        b.subscribe(topic("sim/world/state"), self._on_world)
        b.subscribe(HEALTH, self._on_health, with_key=True)
        b.subscribe(topic("camera/{camera}/image"), self._count("camera/{}/image"), with_key=True)
        b.subscribe(topic("perception/targets"), self._count("perception/targets"), with_key=True)

    # -- callbacks (Zenoh's threads) --------------------------------------------------------
    def _on_clock(self, msg: Any) -> None:
        with self._lock:
            if not self._frozen:
                self._tick = (msg.stamp_ns, time.monotonic())

    def _on_state(self, msg: Any) -> None:
        with self._lock:
            if self._start is None and msg.state != "idle" and self._tick is not None:
                self._start = self._tick
            changed = msg.state != self._state
            self._state = msg.state
        if changed and self.progress:
            print(f"  [{msg.elapsed_s:7.1f} s] {msg.state:9s} {msg.detail}", flush=True)

    def _on_event(self, msg: Any) -> None:
        if self.progress and msg.kind not in ("state",):
            print(f"  {'':11s} {msg.kind}: {msg.detail}", flush=True)

    def _on_summary(self, msg: MissionSummary) -> None:
        with self._lock:
            if self.summary is None:
                self.summary = msg
                self._end = self._tick

    def _on_world(self, msg: WorldState) -> None:
        with self._lock:
            if self.world is None:
                self.world = msg

    def _on_logger(self, msg: Any) -> None:
        if msg.path:  # the components run in this process's directory
            self.log_path = os.path.abspath(msg.path)

    def _on_health(self, msg: Any, key: str) -> None:
        with self._lock:
            self.health[msg.service] = dict(msg.figures) | {
                f"count.{k}": v for k, v in msg.counters.items()
            }

    def _count(self, pattern: str):
        def on(msg: Any, key: str) -> None:
            name = (
                "perception/targets" if "perception" in key else pattern.format(key.split("/")[-2])
            )
            with self._lock:
                if self._start is not None and not self._frozen:
                    self.frames[name] = self.frames.get(name, 0) + 1

        return on

    # -- the result ------------------------------------------------------------------------
    def freeze(self) -> None:
        with self._lock:
            self._frozen = True
            if self._end is None:
                self._end = self._tick

    def close(self) -> None:
        self.bus.close()

    def speed(self) -> tuple[float, float, float]:
        """(achieved speed, sim seconds, wall seconds) over the mission."""
        if self._start is None or self._end is None:
            return 0.0, 0.0, 0.0
        sim_s = (self._end[0] - self._start[0]) / 1e9
        wall_s = self._end[1] - self._start[1]
        return (sim_s / wall_s if wall_s > 0 else 0.0), sim_s, wall_s

    def result(
        self, wall_s: float, requested: float, log_dir: str, restarts: dict[str, int], reason: str
    ) -> dict[str, Any]:
        factor, sim_s, mission_wall_s = self.speed()
        s = self.summary
        base: dict[str, Any] = (
            json.loads(encode(s))
            if s is not None
            else {
                "mission": "",
                "outcome": "failed",
                "reason": reason or "no summary from the sequencer",
                "seen": 0,
                "attempts": 0,
                "grasps": 0,
                "picked": 0,
                "placed": 0,
                "lost": 0,
                "success_rate": 0.0,
                "grasp_rate": 0.0,
                "dive_time_s": 0.0,
                "max_depth_m": 0.0,
                "distance_m": 0.0,
                "navigation": "unknown",
                "species_placed": {},
                "closures": 0,
                "closure_success": 0.0,
                "stones_tried": 0,
                "stones_placed": 0,
                "landings": 0,
                "searched_areas": [],
            }
        )
        in_area = animals_in_area(self.world, base.get("searched_areas", []))
        base["animals_in_area"] = in_area
        base["yield"] = round(base["placed"] / in_area, 4) if in_area else None
        if reason and s is not None:
            base["reason"] = base.get("reason") or reason
        base.pop("stamp_ns", None)
        per_sim = {k: round(v / sim_s, 2) if sim_s > 0 else 0.0 for k, v in self.frames.items()}
        vehicle = self.health.get("sim.vehicle", {})
        base.update(
            speed_factor=round(factor, 2),
            requested_speed=requested,
            sim_time_s=round(sim_s, 1),
            wall_time_s=round(wall_s, 1),
            mission_wall_time_s=round(mission_wall_s, 1),
            log=self.log_path,
            component_logs=log_dir,
            restarts=restarts,
            keeping_up={
                "sim_vehicle_rtf": vehicle.get("rtf"),
                "sim_vehicle_skipped_s": vehicle.get("skipped_s"),
                "frames_per_sim_s": per_sim,
            },
        )
        return base
