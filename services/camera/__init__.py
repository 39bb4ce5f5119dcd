"""The camera service: one process per camera (``name``), any source, frames as JPEG.

    [services.camera_top]
    component = "camera"
    name = "top"
    source = "sim"            # or 0, /dev/video0, rtsp://..., clip.mp4, frames/

Publishes ``camera/<name>/image`` (foxglove.CompressedImage, video QoS: DROP, low priority),
for an H.264 source ``camera/<name>/video`` (foxglove.CompressedVideo), and
``camera/<name>/calibration``; answers ``camera/<name>/info`` and ``camera/<name>/snapshot``.
See docs/camera.md.
"""

import re

from services.camera.source import source_problem
from shared.config import Params, param
from shared.runtime import Component


def _name_problem(name: str) -> str | None:
    if re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        return None
    return f"camera name {name!r} must be letters, digits, _ . - (it is a key segment)"


PARAMS = Params((
    param("name", str, "top", validate=_name_problem, help="the camera's name: the <name> in camera/<name>/... ([A-Za-z0-9_.-])"),
    param("source", str, "sim", validate=source_problem, help="sim, a V4L2 device (0, /dev/video0), a stream URL (rtsp://, udp://, ...), a video file or an image folder"),
    param("width", int, 0, unit="px", min=0, max=7680, help="output width (0: the source's)"),
    param("height", int, 0, unit="px", min=0, max=4320, help="output height (0: the source's)"),
    param("fps", float, 0.0, unit="Hz", min=0.0, max=240.0, help="frame rate cap (0: the source's own; folders 10)"),
    param("jpeg_quality", int, 85, min=10, max=100, help="JPEG quality when (re-)encoding"),
    param("codec", str, "auto", choices=("auto", "jpeg", "h264"),
          help="auto: the source's JPEG or H.264 passes through (anything else becomes JPEG); jpeg: H.264 is decoded and sent as JPEG; h264: as auto, and a V4L2 device is asked for H.264"),
    param("image_fps", float, 5.0, unit="Hz", min=0.0, max=240.0,
          help="video source: JPEGs decoded from it on camera/<name>/image for pixel consumers (perception, snapshot), at most this often in service time (0: none)"),
    param("rtsp_transport", str, "tcp", choices=("tcp", "udp", "auto"),
          help="RTSP over TCP (interleaved), UDP, or FFmpeg's choice (UDP, then TCP)"),
    param("blueos_video", bool, False,
          help="also publish the video as BlueOS's camera manager does: video/<blueos_name>/stream, application/cdr foxglove.CompressedVideo"),
    param("blueos_name", str, "", validate=lambda v: _name_problem(v) if v else None,
          help="the <name> in video/<name>/stream (default: the camera's name)"),
    param("hfov_deg", float, 80.0, unit="deg", min=1.0, max=179.0, help="horizontal field of view for the pinhole calibration (no calibration file, not sim)"),
    param("calibration_file", str, "", help="OpenCV calibration file (camera_matrix, distortion_coefficients, image_width, image_height)"),
    param("calibration_hz", float, 1.0, unit="Hz", min=0.0, max=50.0, help="calibration publish rate (0: never)"),
    param("frame_id", str, "", help="frame id of the images (default camera_<name>)"),
    param("loop", bool, True, help="play video files and image folders again from the start"),
    param("stale_s", float, 2.0, unit="s", min=0.1, max=600.0, help="no frame for this long: health degraded"),
    param("open_timeout_s", float, 5.0, unit="s", min=0.5, max=60.0, help="stream open/read timeout"),
    param("reconnect_min_s", float, 0.5, unit="s", min=0.05, max=60.0, help="first reconnect delay (doubles)"),
    param("reconnect_max_s", float, 5.0, unit="s", min=0.05, max=600.0, help="longest reconnect delay"),
))  # fmt: skip

COMPONENT = Component(
    "camera",
    PARAMS,
    "services.camera.service:run",
    "camera streamer: V4L2, network stream, file, folder or simulator -> JPEG / H.264 on Zenoh",
)
