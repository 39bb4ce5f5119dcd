"""sim.camera: a simulated camera (the simulated hardware). One process per camera.

Renders the seeded world (sim/world) from the vehicle's true pose (``sim/vehicle/truth``), with
the arm (``sim/arm/truth``) and the animals' places (``sim/world/state``), and publishes JPEG
frames on ``sim/camera/<name>/frame`` (``codec = "h264"``: H.264 on ``sim/camera/<name>/video``)
and its pinhole calibration on
``sim/camera/<name>/calibration``; the camera service (``source = "sim"``) republishes them as
the camera's image. See docs/camera.md.

    [sim.camera_top]
    component = "camera"
    name = "top"
"""

from shared.config import Params, param
from shared.runtime import Component
from sim.world.params import WORLD_PARAMS

DEFAULT_HFOV_DEG = {"top": 80.0, "side": 95.0}

PARAMS = Params((
    param("name", str, "top", choices=("top", "side"), help="which camera of shared/frames.py"),
    param("width", int, 640, unit="px", min=64, max=3840, help="image width"),
    param("height", int, 480, unit="px", min=48, max=2160, help="image height"),
    param("fps", float, 5.0, unit="Hz", min=0.1, max=60.0, help="frame rate in sim time"),
    param("hfov_deg", float, 0.0, unit="deg", min=0.0, max=150.0,
          help="horizontal field of view (0: the camera's default, top 80, side 95)"),
    param("jpeg_quality", int, 85, min=10, max=100, help="JPEG quality of the frames"),
    param("codec", str, "jpeg", choices=("jpeg", "h264"),
          help="jpeg: frames on sim/camera/<name>/frame; h264: an H.264 stream on sim/camera/<name>/video (as an H.264 camera sends it)"),
    param("keyframe_s", float, 1.0, unit="s", min=0.0, max=60.0,
          help="h264: a keyframe (with SPS/PPS) at least this often in frames of sim time (0: every frame)"),
    param("max_wall_fps", float, 0.0, unit="Hz", min=0.0, max=1000.0,
          help="cap on frames per wall-clock second (0: none); at high sim speeds frames are skipped"),
    param("calibration_hz", float, 1.0, unit="Hz", min=0.1, max=50.0, help="calibration publish rate (sim time)"),
    param("noise", bool, True, help="sensor noise"),
    param("marine_snow", bool, True, help="lit particles in the water"),
    param("pose_timeout_s", float, 2.0, unit="s", min=0.1, max=60.0,
          help="health is degraded when no vehicle truth arrived for this long (sim time)"),
    *WORLD_PARAMS.items,
))  # fmt: skip

COMPONENT = Component(
    "sim.camera",
    PARAMS,
    "sim.camera.service:run",
    "a simulated camera: renders the seeded seabed world",
)
