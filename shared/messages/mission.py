"""Messages of the mission domain: the sequencer's state, events and summary, its surface
commands, and perception's targets.

Frames: ``ned`` (local world, the DVL's), ``base_link`` (FRD) and ``arm_mount`` (z up), see
shared/frames.py. Positions a detection could not be placed in (no altitude yet, no
calibration, no local position) are ``None``, never NaN.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__ = [
    "AbortRequest",
    "Detection",
    "GraspVerdict",
    "JudgeGrasp",
    "MissionCounts",
    "MissionEvent",
    "MissionSummary",
    "SearchedArea",
    "SequencerState",
    "Targets",
]

Vec3 = tuple[float, float, float]
Species = Literal["sea_cucumber", "urchin", "scallop"]
SPECIES: tuple[str, ...] = ("sea_cucumber", "urchin", "scallop")
# Nominal visible height over the longest side seen from above, by species (a mean over sizes
# with the usual part buried): perception places a detection on the plane through its
# mid-height, the sequencer puts the gripper's palm just above its top.
HEIGHT_OVER_SIZE: dict[str, float] = {"sea_cucumber": 0.155, "urchin": 0.40, "scallop": 0.18}
DEFAULT_SIZE_M: dict[str, float] = {"sea_cucumber": 0.17, "urchin": 0.10, "scallop": 0.10}


def visible_height_m(species: str, size_m: float | None) -> float:
    """The nominal visible height (m) of an animal of this species and seen size."""
    size = size_m if size_m and size_m > 0 else DEFAULT_SIZE_M.get(species, 0.1)
    return HEIGHT_OVER_SIZE.get(species, 0.2) * min(size, 0.3)


# The mission's states (services/sequencer/machine.py holds the transitions and guards).
StateName = Literal[
    "idle",  # loaded, not started
    "prepare",  # arming, switching modes
    "descend",  # going down to the search altitude
    "search",  # flying the search pattern, looking for targets
    "approach",  # moving over a target
    "settle",  # sinking to just above the seabed, holding depth and heading
    "pick",  # the arm reaches, grips, lifts
    "place",  # the arm puts the animal in the basket
    "surface",  # going up at the end (or after an abort/failsafe)
    "paused",  # holding station on the operator's request
    "done",  # final: the mission ended normally
    "aborted",  # final: ended by the operator, a failsafe or a safety guard
    "failed",  # final: the mission script raised
]
Outcome = Literal["running", "completed", "aborted", "failed"]
EventKind = Literal[
    "state",  # a transition (detail: from -> to)
    "target_seen",  # a new target tracked
    "target_lost",  # a target not found again where it was: back to search
    "pick_attempt",
    "pick_result",  # ok: grasped or not
    "place",
    "pause",
    "resume",
    "abort",
    "failsafe",  # the vehicle or manipulator reported a failsafe
    "navigation",  # DVL or timed legs, search legs
    "info",  # a mission script's own note (rov.note)
    "error",
]


class MissionCounts(msgspec.Struct, kw_only=True):
    """What the mission achieved so far.

    ``attempts``: targets the arm tried to pick (a failed grasp is retried within the same
    attempt); ``grasps``: gripper closures, retries included; ``held``: closures perception
    judged to hold an animal; ``stones_tried``: closures it judged to hold a stone (dropped
    back on the seabed); ``stones_placed``: stones released over the basket; ``landings``:
    times the vehicle landed to pick.
    """

    seen: int = 0
    attempts: int = 0
    grasps: int = 0
    picked: int = 0
    placed: int = 0
    lost: int = 0
    held: int = 0
    stones_tried: int = 0
    stones_placed: int = 0
    landings: int = 0


class SequencerState(Message):
    """The sequencer's state at 2 Hz and on every change (``sequencer/state``)."""

    state: StateName
    mission: str  # the mission file
    outcome: Outcome = "running"
    paused: bool = False
    detail: str = ""  # the step in words ("pick sea_cucumber #3, try 2 of 3")
    target_id: int | None = None
    counts: MissionCounts = msgspec.field(default_factory=MissionCounts)
    elapsed_s: float = 0.0  # mission time (sim time in a simulation)
    navigation: Literal["dvl", "timed", "unknown"] = "unknown"


class MissionEvent(Message):
    """One thing that happened in the mission (``sequencer/event``)."""

    kind: EventKind
    state: StateName
    detail: str = ""
    species: str = ""
    target_id: int | None = None
    ok: bool | None = None
    position_ned_m: Vec3 | None = None
    attempt: int = 0


class SearchedArea(msgspec.Struct, kw_only=True):
    """A rectangle the mission searched: centre (NED, m), size (m), heading of its length
    (rad, clockwise from north)."""

    center_ned_m: tuple[float, float]
    length_m: float
    width_m: float
    heading_rad: float = 0.0


class MissionSummary(Message):
    """The end of a mission (``sequencer/summary``), published when it ends and then at 1 Hz.

    ``success_rate`` is placed / attempts (targets tried; 0 with no attempt);
    ``grasp_rate`` is picked / grasps (gripper closures, retries included); ``closures`` the
    gripper closures (= ``grasps``), ``closure_success`` the closures perception judged to hold
    an animal over ``closures``; ``searched_areas`` the rectangles the mission searched
    (``seapick dive`` counts the world's animals in them: ``animals_in_area``, ``yield``).
    """

    mission: str
    outcome: Literal["completed", "aborted", "failed"]
    reason: str = ""
    seen: int = 0
    attempts: int = 0
    grasps: int = 0
    picked: int = 0
    placed: int = 0
    lost: int = 0
    success_rate: float = 0.0
    grasp_rate: float = 0.0
    dive_time_s: float = 0.0
    max_depth_m: float = 0.0
    distance_m: float = 0.0
    navigation: Literal["dvl", "timed", "unknown"] = "unknown"
    species_placed: dict[str, int] = {}
    closures: int = 0
    closure_success: float = 0.0
    stones_tried: int = 0
    stones_placed: int = 0
    landings: int = 0
    searched_areas: list[SearchedArea] = []


class AbortRequest(Message):
    """Abort the mission (``sequencer/cmd/abort``): the arm stops and vents, the vehicle
    surfaces (``surface``) or holds its depth."""

    reason: Annotated[str, msgspec.Meta(max_length=200)] = "operator abort"
    surface: bool = True


class Detection(msgspec.Struct, kw_only=True):
    """One animal in one frame: what, how sure, where in the image and around the vehicle."""

    species: Species
    confidence: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
    box_px: tuple[int, int, int, int]  # x, y, width, height (OpenCV's boundingRect)
    center_px: tuple[float, float]
    size_m: float | None = None  # longest side on the seabed plane
    position_base_link_m: Vec3 | None = None
    position_arm_m: Vec3 | None = None  # arm_mount frame: the point to reach
    position_ned_m: Vec3 | None = None
    # perception's identity of the animal across frames: the same id while it stays in view
    track_id: int | None = None
    # in ``Targets.rejected``: what this look-alike of ``species`` is ("stone", "shell")
    lookalike: Literal["stone", "shell"] | None = None


class Targets(Message):
    """Perception's answer for one top-camera frame (``perception/targets``).

    ``stamp_ns`` is the frame's stamp; ``altitude_m`` the range used to place the targets and
    ``vehicle_position_ned_m`` / ``vehicle_yaw_rad`` the vehicle's pose (the telemetry nearest
    the frame) the ``ned`` positions were computed with.
    """

    camera: str
    sequence: int = 0
    detector: str = ""
    altitude_m: float | None = None
    vehicle_position_ned_m: Vec3 | None = None
    vehicle_yaw_rad: float | None = None
    # the image between the gripper's fingers (a few pixels, BGR row-major): what it holds
    gripper_patch: list[int] | None = None
    detections: list[Detection] = []
    # look-alikes perception rejected (stones shaped like animals, empty shells): not targets
    rejected: list[Detection] = []
    latency_ms: float = 0.0


GraspStep = Literal["reference", "gripper", "spot"]
Verdict = Literal["held", "missed", "stone", "unknown"]


class JudgeGrasp(Message):
    """Ask perception to judge a grasp (``perception/cmd/judge_grasp``), in three steps the
    sequencer takes as it moves the arm:

    - ``reference``: the empty gripper is closed over the basket: learn how it looks;
    - ``gripper``: the gripper closed on the target and is back over the basket: how much the
      view between its fingers changed, and whether what it holds is a stone;
    - ``spot``: the gripper opened over the basket: is an animal still lying at the spot
      (``spot_ned_m``, else ``spot_base_link_m``)? The final verdict, also published on
      ``perception/grasp``.

    Perception looks at up to ``frames`` frames stamped after ``after_ns`` (the arm settled).
    """

    step: GraspStep
    track_id: int | None = None
    target_id: int | None = None  # the mission's id of the target (echoed)
    species: Species | None = None
    spot_ned_m: tuple[float, float] | None = None
    spot_base_link_m: tuple[float, float] | None = None
    radius_m: Annotated[float, msgspec.Meta(gt=0.0, le=2.0)] = 0.10
    frames: Annotated[int, msgspec.Meta(ge=1, le=50)] = 8
    after_ns: int = 0
    timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=120.0)] = 6.0


class GraspVerdict(Message):
    """Perception's verdict on a grasp (the reply to ``judge_grasp``; the final one, of the
    ``spot`` step, on ``perception/grasp``): ``held`` (the gripper holds the animal),
    ``missed``, ``stone`` (it holds a stone) or ``unknown`` (too few frames; the
    ``reference`` step's reply). ``view_change`` is the mean grey-level change between the
    fingers from the closed, empty gripper; ``spot_frames`` the frames looked at the spot,
    ``spot_seen`` those with an animal there."""

    step: GraspStep
    verdict: Verdict
    confidence: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.0
    track_id: int | None = None
    target_id: int | None = None
    view_change: float | None = None
    spot_frames: int = 0
    spot_seen: int = 0
    frames: int = 0  # frames the step looked at
    detail: str = ""
