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
    param("track_radius_m", float, 0.15, unit="m", min=0.01, max=2.0,
          help="a detection this close to a track's last point (ned, else base_link) keeps its id"),
    param("track_timeout_s", float, 3.0, unit="s", min=0.1, max=60.0,
          help="a track not seen for this long ends (seen again: a new id)"),
    param("held_change", float, 10.0, min=0.0, max=255.0,
          help="grasp verdict: a view change between the fingers (grey levels) meaning held"),
    param("empty_change", float, 5.0, min=0.0, max=255.0,
          help="grasp verdict: at most this change, the gripper is empty"),
    param("full_change", float, 25.0, min=0.0, max=255.0,
          help="grasp verdict: at least this change, held even with an animal at the spot"),
    param("seen_again", int, 2, min=1, max=20,
          help="grasp verdict: frames with an animal at the spot meaning it is still there"),
    param("stone_max_chroma", float, 14.0, min=0.0, max=255.0,
          help="grasp verdict: what is held is a stone if its colour channels differ this little"),
    param("lookalike_min_halo", float, 0.08, min=0.0, max=2.0,
          help="an 'urchin' whose ring outside is darkened and purple less than this (spines, "
               "over its own contrast) ..."),
    param("lookalike_min_roughness", float, 1.05, min=1.0, max=2.0,
          help="... and whose outline is smoother than this (length over its convex hull's) "
               "is a stone (rejected)"),
    param("lookalike_min_valve", float, 0.4, min=0.0, max=10.0,
          help="a 'scallop' with a pale region this big (in its areas) beside it is an empty "
               "shell (its open inner valve; rejected)"),
))  # fmt: skip

COMPONENT = Component(
    "perception",
    PARAMS,
    "services.perception.service:run",
    "detects animals in the top camera and places them in base_link/arm/ned",
)
