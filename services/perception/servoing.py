"""Visual servoing in the perception service (no I/O): the target the sequencer set
(``perception/cmd/servo``) and, per frame, its offset from the arm's tip (``perception/servo``;
the measurement itself is servo.py's)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from services.perception.servo import find_tip, open_fraction, target_body
from shared.bus import Reject
from shared.frames import body_to_arm
from shared.messages import Accepted, CompressedImage, ServoOffset, ServoTarget

if TYPE_CHECKING:
    from services.perception.service import Perception


def _r(values, digits: int = 4) -> tuple:
    return tuple(round(float(v), digits) for v in values)


class Servoing:
    def __init__(self, perception: Perception) -> None:
        self.p = perception
        self.target: ServoTarget | None = None

    def on_target(self, req: ServoTarget) -> Accepted:
        if not req.active:
            self.target = None
            return Accepted(detail="servoing stopped")
        if req.position_ned_m is None and req.position_base_link_m is None:
            raise Reject("servo target needs position_ned_m or position_base_link_m")
        self.target = req
        return Accepted(detail=f"servoing on target {req.target_id} (track {req.track_id})")

    def measure(self, frame: CompressedImage) -> ServoOffset | None:
        """This frame's measurement while a target is set (None: no target, or the frame was
        not decoded)."""
        req, p = self.target, self.p
        if req is None or p.frame is None or p.frame[0] != frame.stamp_ns:
            return None
        _, img, t = p.frame
        out = dict(
            stamp_ns=frame.stamp_ns,
            camera=p.config.camera,
            sequence=frame.sequence,
            target_id=req.target_id,
            track_id=req.track_id,
        )
        if p.camera is None or p.backbone is None:
            return ServoOffset(**out, detail="no calibration or arm state yet")
        seen = find_tip(img, p.camera, p.backbone, open_fraction(p.gripper))
        if isinstance(seen, str):
            return ServoOffset(**out, detail=seen)
        out.update(tip_found=True, tip_px=_r(seen.tip_px, 2), tip_model_px=_r(seen.model_px, 2))
        out["tip_pixels"] = seen.pixels
        pose = (None, 0.0, 0.0, 0.0) if t is None else (
            t.position_ned_m if t.local_position_valid else None, t.roll_rad, t.pitch_rad, t.yaw_rad
        )  # fmt: skip
        body = target_body(req.position_ned_m, req.position_base_link_m, *pose)
        if body is None:
            return ServoOffset(**out, detail="no vehicle position to see the target from")
        mid = body - np.array([0.0, 0.0, req.height_m / 2])
        uv = p.camera_pixel(mid)
        d_body = body[:2] - seen.tip_body_m[:2]
        offset = (float(d_body[0]), -float(d_body[1]))  # arm_mount: y to port
        return ServoOffset(
            **out,
            target_px=_r(uv, 2),
            offset_px=_r((uv[0] - seen.tip_px[0], uv[1] - seen.tip_px[1]), 2),
            offset_arm_m=_r(offset),
            offset_m=round(float(np.hypot(*offset)), 4),
            target_arm_m=_r(body_to_arm(body)),
        )
