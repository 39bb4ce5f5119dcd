"""services.perception: finds animals in the top camera and places them around the vehicle.

Runs a detector (detector.py: classical OpenCV by default, behind an interface) on each frame
of ``camera/<camera>/image``, masks the vehicle's own arm and basket (selfmask.py), and places
each detection on the seabed plane at the measured altitude (localise.py), publishing
``perception/targets``. See docs/mission.md.
"""

from shared.config import Params, param
from shared.runtime import Component

PARAMS = Params((
    param("camera", str, "top", help="the camera to look through (its calibration is used)"),
    param("detector", str, "colour", choices=("colour",), help="which detector runs"),
    param("min_confidence", float, 0.5, min=0.0, max=1.0, help="drop detections below this"),
    param("telemetry_max_age_s", float, 3.0, unit="s", min=0.05, max=10.0,
          help="older vehicle telemetry: detections are published without positions"),
    param("basket_mouth_m", list, [0.20, 0.17, 0.34], item_type=float,
          help="basket's open top centre in base_link (m), masked out of the image"),
    param("basket_size_m", list, [0.16, 0.10, 0.10], item_type=float,
          help="basket length (x), width (y), depth (z), m"),
))  # fmt: skip

COMPONENT = Component(
    "perception",
    PARAMS,
    "services.perception.service:run",
    "detects animals in the top camera and places them in base_link/arm/ned",
)
