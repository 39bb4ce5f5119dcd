"""Targets the mission knows (pure): perception's tracks, kept over the whole dive.

Perception owns an animal's identity across frames (``Detection.track_id``, stable while it
stays in view) and its NED position; this tracker consumes them: a detection joins the target
its track id already belongs to; an id not seen before (the animal came back into view) joins
the nearest target of the same species within ``match_radius_m``, else starts a new target. A track's position is the running mean of its recent hits. Status:

- ``new``: seen, not yet handled (the search yields it once it has ``min_hits``)
- ``active``: being handled (approach, pick)
- ``lost``: not found again where it was: the search yields it again when it is re-seen
- ``picked``: in the gripper / basket; ``failed``: gave up after the retries; ``skipped``:
  the mission script let it go
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

TrackStatus = Literal["new", "active", "lost", "picked", "failed", "skipped"]
DONE: frozenset[str] = frozenset({"picked", "failed", "skipped"})


@dataclass
class Target:
    """One animal the mission tracks. ``position_ned_m`` is (north, east) on the seabed."""

    id: int
    species: str
    position_ned_m: tuple[float, float]
    size_m: float | None = None
    confidence: float = 0.0
    hits: int = 0
    first_seen_s: float = 0.0
    last_seen_s: float = 0.0
    status: TrackStatus = "new"
    attempts: int = 0
    lost: int = 0
    errors: int = 0
    announced: bool = False  # its target_seen event was sent
    track_id: int | None = None  # perception's newest track id of it
    _recent: list[tuple[float, float]] = field(default_factory=list, repr=False)

    def distance_to(self, north_m: float, east_m: float) -> float:
        return math.hypot(self.position_ned_m[0] - north_m, self.position_ned_m[1] - east_m)


@dataclass
class Tracker:
    match_radius_m: float = 0.3
    min_hits: int = 2
    min_confidence: float = 0.7  # a track is offered once a sighting was this sure
    window: int = 5
    tracks: list[Target] = field(default_factory=list)
    _next_id: int = 1
    _by_track: dict[int, Target] = field(default_factory=dict)

    def update(
        self,
        species: str,
        north_m: float,
        east_m: float,
        t_s: float,
        size_m: float | None = None,
        confidence: float = 0.0,
        track_id: int | None = None,
    ) -> Target:
        """Add one placed detection (with perception's track id); returns its target."""
        best = self._by_track.get(track_id) if track_id is not None else None
        if best is None:
            best = self.nearest(species, north_m, east_m, self.match_radius_m, include_done=True)
        if best is None:
            best = Target(self._next_id, species, (north_m, east_m), first_seen_s=t_s)
            self._next_id += 1
            self.tracks.append(best)
        if track_id is not None:
            self._by_track[track_id] = best
            best.track_id = track_id
        if best.status in DONE:  # a handled animal seen again (dropped, on its way): no move
            best.last_seen_s = t_s
            return best
        best._recent.append((north_m, east_m))
        del best._recent[: -self.window]
        n = len(best._recent)
        best.position_ned_m = (
            sum(p[0] for p in best._recent) / n,
            sum(p[1] for p in best._recent) / n,
        )
        best.hits += 1
        best.last_seen_s = t_s
        best.confidence = max(best.confidence, confidence)
        if size_m is not None:
            best.size_m = size_m if best.size_m is None else 0.7 * best.size_m + 0.3 * size_m
        if best.status == "lost":
            best.status = "new"  # re-found: the search will yield it again
        return best

    def nearest(
        self,
        species: str | None,
        north_m: float,
        east_m: float,
        radius_m: float,
        include_done: bool = False,
    ) -> Target | None:
        best, best_d = None, radius_m
        for t in self.tracks:
            if species is not None and t.species != species:
                continue
            if t.status in DONE and not include_done:
                continue
            d = t.distance_to(north_m, east_m)
            if d <= best_d:
                best, best_d = t, d
        return best

    def ready(self, species: frozenset[str] | set[str]) -> list[Target]:
        """Tracks the search should yield now: new, confirmed, of a wanted species."""
        return [
            t
            for t in self.tracks
            if t.status == "new"
            and t.hits >= self.min_hits
            and t.species in species
            and t.confidence >= self.min_confidence
        ]

    def get(self, target_id: int) -> Target | None:
        return next((t for t in self.tracks if t.id == target_id), None)
