"""Perception's frames, for the mission API (a mixin of ``Rov``): every ``perception/targets``
message kept (the newest 50) for the picker, and each detection handed to the mission's
tracker with perception's track id and NED position (services/sequencer/pick/sight.py places
it only without a DVL, with the dead-reckoned position).
"""

from __future__ import annotations

from typing import Any

from services.sequencer.pick.sight import detection_ned
from services.sequencer.stream import Stream
from shared.messages import ServoOffset, Targets


class Sightings:
    """``next_frame`` and the targets subscription (needs ``tracker``, ``runtime``,
    ``telemetry``, ``clock``, ``_picker``)."""

    _frames: Stream
    _servo: Stream
    tracker: Any
    runtime: Any
    clock: Any
    _picker: Any
    telemetry: Any

    def _on_targets(self, msg: Targets) -> None:
        self._frames.append(msg)
        if self.telemetry is None:
            return
        now = self.clock.now()
        for det in msg.detections:
            if det.position_base_link_m is None or self._picker.ignore(det.position_base_link_m):
                continue
            ned = detection_ned(self, det)  # type: ignore[arg-type]
            if ned is None:
                continue
            track = self.tracker.update(
                det.species,
                float(ned[0]),
                float(ned[1]),
                now,
                det.size_m,
                det.confidence,
                track_id=det.track_id,
            )
            if track.hits == self.tracker.min_hits and not track.announced:
                track.announced = True
                self.runtime.record.counts.seen += 1
                self.runtime.event(
                    "target_seen",
                    species=track.species,
                    target_id=track.id,
                    position_ned_m=(*track.position_ned_m, float(ned[2])),
                    detail=f"{track.species} #{track.id} ({det.confidence:.2f})",
                )

    async def next_frame(self, after_ns: int, timeout_s: float = 2.0) -> Targets | None:
        """The next perception frame stamped after ``after_ns`` (None if none in time)."""
        return await self._frames.next(after_ns, timeout_s)

    async def next_servo(self, after_ns: int, timeout_s: float = 2.0) -> ServoOffset | None:
        """The next ``perception/servo`` measurement stamped after ``after_ns``."""
        return await self._servo.next(after_ns, timeout_s)
