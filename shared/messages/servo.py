"""Messages of visual servoing: the sequencer names the target (``perception/cmd/servo``),
perception measures the target's offset from the arm's tip in each top-camera frame
(``perception/servo``) and the sequencer corrects the arm's goal from it until it is small.

Frames: ``base_link`` (FRD) and ``arm_mount`` (z up, x forward, y port), see shared/frames.py.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from shared.messages.base import Message

__all__ = ["ServoOffset", "ServoTarget"]

Vec3 = tuple[float, float, float]


class ServoTarget(Message):
    """Measure the offset of this target from the arm's tip in every frame (``active``), or
    stop (``active=false``). The target's seabed point as perception placed it: ``ned`` with a
    DVL (seen from each frame's pose), else ``base_link`` (the vehicle holds still: landed);
    ``height_m`` its visible height (the plane its outline is on)."""

    active: bool = True
    target_id: int | None = None  # the mission's id of the target (echoed)
    track_id: int | None = None
    position_ned_m: Vec3 | None = None
    position_base_link_m: Vec3 | None = None
    height_m: Annotated[float, msgspec.Meta(ge=0.0, le=0.5)] = 0.0


class ServoOffset(Message):
    """One top-camera frame's measurement (``perception/servo``, at the camera's frame rate
    while a target is set): where the arm's tip (the gripper's palm, found by its fingers in
    the image) and the target are in the image, and the target's horizontal offset from the
    tip (target minus tip) in ``arm_mount``. ``stamp_ns`` is the frame's stamp. ``tip_found``
    false (``detail`` says why): no offset."""

    camera: str
    sequence: int = 0
    target_id: int | None = None
    track_id: int | None = None
    tip_found: bool = False
    tip_px: tuple[float, float] | None = None  # the palm, as measured
    tip_model_px: tuple[float, float] | None = None  # the palm, where the arm's model puts it
    target_px: tuple[float, float] | None = None
    offset_px: tuple[float, float] | None = None  # target minus tip
    offset_arm_m: tuple[float, float] | None = None  # target minus tip, arm_mount x, y
    offset_m: float | None = None  # its length
    target_arm_m: Vec3 | None = None  # the target's seabed point in arm_mount at the frame
    tip_pixels: int = 0  # finger pixels found
    detail: str = ""
