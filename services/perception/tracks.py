"""Identity across frames (pure): each placed detection gets a track id, the same while the
animal stays in view.

A detection joins the nearest live track within ``radius_m`` (of its species; of another
species within half of it: from higher up a species can be mistaken), each track taking at
most one detection per frame, nearest pairs first; otherwise it starts a new track. Tracks
are matched on their ``ned`` points when the frame has them (a DVL), else on ``base_link``
points (the vehicle moves little between two frames). A track not seen for ``timeout_s``
ends; an animal seen again later gets a new id (the mission's tracker joins it to what it
knew by position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Point = tuple[float, float]


@dataclass
class _Track:
    id: int
    species: str
    point: Point
    frame: str  # "ned" or "base_link"
    seen_s: float


@dataclass
class FrameTracker:
    radius_m: float = 0.15
    timeout_s: float = 3.0
    tracks: list[_Track] = field(default_factory=list)
    _next_id: int = 1

    def assign(
        self, t_s: float, detections: list[tuple[str, Point | None, Point | None]]
    ) -> list[int | None]:
        """Track ids for one frame's detections, each (species, ned xy, base_link xy); None
        for a detection with neither point (not placed)."""
        self.tracks = [t for t in self.tracks if t_s - t.seen_s <= self.timeout_s]
        pairs = []
        for i, (species, ned, body) in enumerate(detections):
            for k, tr in enumerate(self.tracks):
                point = ned if tr.frame == "ned" else body
                if point is None:
                    continue
                d = math.dist(point, tr.point)
                limit = self.radius_m if tr.species == species else self.radius_m / 2
                if d <= limit:
                    pairs.append((tr.species != species, d, i, k))
        ids: list[int | None] = [None] * len(detections)
        taken: set[int] = set()
        for _, _, i, k in sorted(pairs):
            if ids[i] is not None or k in taken:
                continue
            tr, (species, ned, body) = self.tracks[k], detections[i]
            ids[i] = tr.id
            taken.add(k)
            tr.point, tr.species, tr.seen_s = (ned if tr.frame == "ned" else body), species, t_s  # type: ignore[assignment]
        for i, (species, ned, body) in enumerate(detections):
            if ids[i] is not None or (ned is None and body is None):
                continue
            frame, point = ("ned", ned) if ned is not None else ("base_link", body)
            self.tracks.append(_Track(self._next_id, species, point, frame, t_s))  # type: ignore[arg-type]
            ids[i] = self._next_id
            self._next_id += 1
        return ids
