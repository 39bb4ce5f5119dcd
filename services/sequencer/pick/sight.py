"""Seeing the target again (``reacquire``): fresh perception frames, the detection nearest the
target, medians over the frames. Positions are perception's (``ned`` with a DVL: each frame
placed with the vehicle's pose when it was taken); only without a DVL does the mission place a
detection itself, with its dead-reckoned position (the one estimate perception cannot have).
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shared.frames import body_to_ned
from shared.messages import Detection

if TYPE_CHECKING:
    from services.sequencer.pick.picker import Picker
    from services.sequencer.rov import Rov
    from services.sequencer.tracker import Target


@dataclass(frozen=True)
class Seen:
    """A target found again: its seabed point in arm_mount as seen, in ned (with a DVL: the
    median over the frames), its size, its spot on the seabed (ne), its spot in base_link
    (xy, for the verdict without a DVL) and perception's track id."""

    arm_m: np.ndarray
    ned_m: np.ndarray | None
    size_m: float | None
    spot_ne: tuple[float, float]
    spot_body: tuple[float, float] | None = None
    track_id: int | None = None


def detection_ned(rov: Rov, det: Detection) -> np.ndarray | None:
    """The seabed point under a detection in ned: perception's with a DVL, else placed from
    base_link with the mission's dead-reckoned position."""
    if det.position_ned_m is not None and rov.vehicle.has_dvl:
        return np.asarray(det.position_ned_m, float)
    t = rov.telemetry
    if t is None or det.position_base_link_m is None:
        return None
    n, e = rov.position_ne()
    return body_to_ned(
        np.asarray(det.position_base_link_m),
        (n, e, t.depth_m or 0.0),
        t.roll_rad,
        t.pitch_rad,
        t.yaw_rad,
    )


def nearest(rov: Rov, detections: list[Detection], target: Target, radius_m: float) -> Any:
    """The detection nearest the target: perception's track of it if in the frame, else of
    its species within ``radius_m``, else of any species within half of it (seen from higher
    up, a species can be mistaken). Returns (detection, ned, distance) or None."""
    best = None
    for det in detections:
        ned = detection_ned(rov, det)
        if ned is None or det.position_arm_m is None:
            continue
        d = target.distance_to(float(ned[0]), float(ned[1]))
        same_track = det.track_id is not None and det.track_id == target.track_id
        limit = radius_m if det.species == target.species or same_track else radius_m / 2
        rank = (not same_track, det.species != target.species, d)
        if d <= limit and (best is None or rank < best[3]):
            best = (det, ned, d, rank)
    return None if best is None else best[:3]


async def reacquire(p: Picker, target: Target, radius_m: float, first: bool = False) -> Seen | None:
    """The target in fresh frames (medians over ``frames_to_confirm``), or None. Close up, its
    species is what most of these frames say. Before the first grasp it must be seen in
    ``frames_to_confirm`` of them, surely (``min_confidence``): up close a real animal shows in
    nearly every frame, a glint of sand that looked like one from higher up does not."""
    rov, s = p.rov, p.rov.settings
    after = p.settled_ns()
    found_all, looked = [], 0
    while looked < 2 * s.frames_to_confirm and len(found_all) < s.frames_to_confirm:
        msg = await rov.next_frame(after, timeout_s=s.frame_timeout_s)
        if msg is None:
            break
        after, looked = msg.stamp_ns, looked + 1
        found = nearest(rov, msg.detections, target, radius_m)
        if found is not None:
            found_all.append(found)
    need = s.frames_to_confirm if first else max(2, s.frames_to_confirm // 2 + 1)
    if len(found_all) < need:
        p.last_look = f"{len(found_all)} of {looked} frames"
        return None
    dets = [f[0] for f in found_all]
    sure = statistics.median(d.confidence for d in dets)
    if first and sure < s.min_confidence:
        p.last_look = f"seen, but only {sure:.2f} sure"
        return None
    kinds = [d.species for d in dets]
    species = max(set(kinds), key=kinds.count)
    if species != target.species:
        rov.runtime.event(
            "info",
            target_id=target.id,
            species=species,
            detail=f"#{target.id} is a {species} up close, not a {target.species}",
        )
        target.species = species
    known = [d.size_m for d in dets if d.species == species and d.size_m is not None]
    ned = np.median(np.asarray([f[1] for f in found_all], float), axis=0)
    bodies = [d.position_base_link_m[:2] for d in dets if d.position_base_link_m is not None]
    tracks = [d.track_id for d in dets if d.track_id is not None]
    if tracks:
        target.track_id = max(set(tracks), key=tracks.count)
    return Seen(
        np.median(np.asarray([d.position_arm_m for d in dets], float), axis=0),
        ned if rov.vehicle.has_dvl else None,
        statistics.median(known) if known else None,
        (float(ned[0]), float(ned[1])),
        tuple(float(v) for v in np.median(np.asarray(bodies), axis=0)) if bodies else None,  # type: ignore[arg-type]
        target.track_id,
    )
