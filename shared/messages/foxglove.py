"""Foxglove well-known schemas, field for field (https://docs.foxglove.dev/docs/visualization/message-schemas).

Foxglove decodes JSON messages whose schema has exactly these names and fields.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import FoxgloveMessage, Time


class Log(FoxgloveMessage):
    """foxglove.Log. level: 0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL."""

    __schema__ = "foxglove.Log"
    level: Annotated[int, msgspec.Meta(ge=0, le=5)]
    message: str
    name: str
    file: str = ""
    line: Annotated[int, msgspec.Meta(ge=0)] = 0


class CompressedImage(FoxgloveMessage):
    """foxglove.CompressedImage; ``sequence`` is seapick's frame counter (extra field)."""

    __schema__ = "foxglove.CompressedImage"
    frame_id: str
    data: bytes
    format: Literal["jpeg", "png", "webp", "avif"]
    sequence: Annotated[int, msgspec.Meta(ge=0)] = 0


class CompressedVideo(FoxgloveMessage):
    """foxglove.CompressedVideo: one access unit (H.264: Annex B, SPS/PPS with every keyframe);
    ``sequence`` is seapick's frame counter (extra field, as on CompressedImage)."""

    __schema__ = "foxglove.CompressedVideo"
    frame_id: str
    data: bytes
    format: Literal["h264", "h265", "vp9", "av1"]
    sequence: Annotated[int, msgspec.Meta(ge=0)] = 0


class CameraCalibration(FoxgloveMessage):
    """foxglove.CameraCalibration: pinhole intrinsics (K, P row-major) and distortion D."""

    __schema__ = "foxglove.CameraCalibration"
    frame_id: str
    width: Annotated[int, msgspec.Meta(ge=0)]
    height: Annotated[int, msgspec.Meta(ge=0)]
    distortion_model: str
    D: list[float]
    K: Annotated[list[float], msgspec.Meta(min_length=9, max_length=9)]
    R: Annotated[list[float], msgspec.Meta(min_length=9, max_length=9)]
    P: Annotated[list[float], msgspec.Meta(min_length=12, max_length=12)]


class Vector3(msgspec.Struct):
    x: float
    y: float
    z: float


class Quaternion(msgspec.Struct):
    x: float
    y: float
    z: float
    w: float


class Pose(msgspec.Struct):
    position: Vector3
    orientation: Quaternion


class Color(msgspec.Struct):
    r: float
    g: float
    b: float
    a: float


class Point3(msgspec.Struct):
    x: float
    y: float
    z: float


class FrameTransform(FoxgloveMessage):
    """foxglove.FrameTransform: child_frame_id's pose in parent_frame_id."""

    __schema__ = "foxglove.FrameTransform"
    parent_frame_id: str
    child_frame_id: str
    translation: Vector3
    rotation: Quaternion


class FrameTransforms(msgspec.Struct, kw_only=True):
    """foxglove.FrameTransforms (no timestamp of its own: each transform has one)."""

    __schema__ = "foxglove.FrameTransforms"
    transforms: list[FrameTransform]

    @property
    def stamp_ns(self) -> int:
        return max((t.stamp_ns for t in self.transforms), default=0)


class LinePrimitive(msgspec.Struct, kw_only=True):
    """foxglove.LinePrimitive. type: 0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST."""

    type: Annotated[int, msgspec.Meta(ge=0, le=2)]
    pose: Pose
    thickness: float
    scale_invariant: bool
    points: list[Point3]
    color: Color
    colors: list[Color] = []
    indices: list[int] = []


class SpherePrimitive(msgspec.Struct, kw_only=True):
    pose: Pose
    size: Vector3
    color: Color


class CubePrimitive(msgspec.Struct, kw_only=True):
    pose: Pose
    size: Vector3
    color: Color


class TextPrimitive(msgspec.Struct, kw_only=True):
    pose: Pose
    billboard: bool
    font_size: float
    scale_invariant: bool
    color: Color
    text: str


class KeyValuePair(msgspec.Struct):
    key: str
    value: str


class Duration(msgspec.Struct):
    sec: int
    nsec: Annotated[int, msgspec.Meta(ge=0, lt=1_000_000_000)]


class SceneEntity(msgspec.Struct, kw_only=True):
    """foxglove.SceneEntity (the primitive lists seapick draws; the rest stay empty)."""

    timestamp: Time
    frame_id: str
    id: str
    lifetime: Duration
    frame_locked: bool
    metadata: list[KeyValuePair] = []
    arrows: list[dict] = []
    cubes: list[CubePrimitive] = []
    spheres: list[SpherePrimitive] = []
    cylinders: list[dict] = []
    lines: list[LinePrimitive] = []
    triangles: list[dict] = []
    texts: list[TextPrimitive] = []
    models: list[dict] = []


class SceneEntityDeletion(msgspec.Struct, kw_only=True):
    timestamp: Time
    type: Annotated[int, msgspec.Meta(ge=0, le=1)]
    id: str


class SceneUpdate(msgspec.Struct, kw_only=True):
    """foxglove.SceneUpdate."""

    __schema__ = "foxglove.SceneUpdate"
    deletions: list[SceneEntityDeletion] = []
    entities: list[SceneEntity] = []

    @property
    def stamp_ns(self) -> int:
        return max((e.timestamp.to_ns() for e in self.entities), default=0)


def identity_pose() -> Pose:
    return Pose(position=Vector3(0.0, 0.0, 0.0), orientation=Quaternion(0.0, 0.0, 0.0, 1.0))
