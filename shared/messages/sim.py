"""Messages of the sim domain (see docs/architecture.md). Export every type in __all__."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__: list[str] = ["AnimalState", "WorldState"]

# -- the seabed world's dynamic state (sim.world publishes; sim.camera renders it) -------------
AnimalPlace = Literal["seabed", "gripper", "basket"]


class AnimalState(msgspec.Struct, kw_only=True):
    """Where one animal of the seeded world is now (``id`` indexes ``World.animals``).

    On the seabed it lies at ``north_m``/``east_m`` (NED) with its long axis at ``yaw_rad``
    from north; an animal that was moved lies on the sand (no longer buried).
    """

    id: Annotated[int, msgspec.Meta(ge=0)]
    place: AnimalPlace = "seabed"
    north_m: float = 0.0
    east_m: float = 0.0
    yaw_rad: float = 0.0


class WorldState(Message):
    """Every animal's place; ``seed`` names the world (sim/world generates it from the seed).

    ``lookalikes`` (optional): the places of the world's look-alikes (stones shaped like
    animals, empty shells; ``id`` indexes ``World.lookalikes``) that have left the seabed or
    moved; one in the basket counts as a non-animal placed.
    """

    seed: Annotated[int, msgspec.Meta(ge=0)]
    animals: list[AnimalState] = []
    lookalikes: list[AnimalState] = []


# -- the simulated pneumatic driver and soft arm (sim/pneumatic, sim/arm) ----------------------
class PneumaticTruth(Message):
    """What the simulated driver really does: true channel pressures (gauge, Pa, 10 channels),
    the setpoints it accepted, its watchdog and the frames it accepted or rejected."""

    pressures_pa: list[float] = []
    setpoints_pa: list[float] = []
    plugged: bool = True  # the pty exists (``unplug`` removes it)
    armed: bool = False
    vented: bool = True
    vent_reason: Literal["", "power-on", "command", "watchdog"] = "power-on"
    watchdog_trips: int = 0
    last_watchdog_delay_s: float = 0.0  # last valid frame -> watchdog vent (driver time)
    last_frame_age_s: float = -1.0  # since the last valid host frame (-1: none yet)
    frames_ok: int = 0  # valid host frames acted on
    frames_rejected: int = 0  # bad CRC/length, and valid frames refused with a NAK
    counters: dict[str, int] = {}


class PneumaticInject(Message, forbid_unknown_fields=True):
    """``sim/pneumatic/inject``: unplug (remove the pty) or replug (create a new one)."""

    action: Literal["unplug", "replug"]


class ArmTruth(Message):
    """The simulated soft arm's true pose (arm_mount frame, m) from the true pressures."""

    tip_m: list[float] = []
    backbone_m: list[list[float]] = []
    chamber_lengths_m: list[float] = []  # l1, l2, l3, le
    differential_pa: list[float] = []  # bending 1-3, elongation, gripper (inside - water)
    depth_m: float = 0.0  # the arm's true depth
    gripper_closure: float = 0.0  # 0 open .. 1 closed
    gripper_closed: bool = False


__all__ += ["ArmTruth", "PneumaticInject", "PneumaticTruth"]


# -- the simulated vehicle (sim/vehicle) -------------------------------------------------------
Vec3 = tuple[float, float, float]
_Seconds = Annotated[float, msgspec.Meta(gt=0, le=3600, description="seconds of sim time")]
_Speed = Annotated[float, msgspec.Meta(ge=-5, le=5, description="m/s")]
_Place = Annotated[float, msgspec.Meta(ge=-10000, le=10000, description="m")]


class SimVehicleTruth(Message):
    """The simulated vehicle's true state (sim only): ``ned`` position of base_link's origin,
    NED velocity, attitude, the seabed under it and the water current there.

    ``altitude_m`` is base_link's origin above the seabed (vertical); the autopilot's own
    readings (depth sensor, DVL, echosounder) are on MAVLink, with their noise.
    """

    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0  # heading from north, -pi..pi
    yaw_rate_rad_s: float = 0.0
    depth_m: float = 0.0
    altitude_m: float = 0.0
    seabed_depth_m: float = 0.0
    bottom_contact: bool = False
    current_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    thrust_n: list[float] = []  # the six thrusters (vectored frame order), N
    armed: bool = False
    mode: str = ""  # ArduSub mode name; "" while the autopilot reboots
    autopilot_up: bool = True
    leak: bool = False
    depth_sensor_fault: bool = False
    battery_v: float = 0.0


class SimVehicleInject(Message, forbid_unknown_fields=True):
    """``sim/vehicle/cmd/inject``: faults and changes for tests. Set what to change; unset
    fields are left as they are. ``reboot_s``: the autopilot stops (no MAVLink, motors off)
    for that long, then boots afresh; ``mute_gcs_s``: it ignores every incoming MAVLink message
    for that long (GCS failsafe tests while the vehicle service stays up)."""

    leak: bool | None = None
    depth_sensor_fault: bool | None = None
    reboot_s: _Seconds | None = None
    mute_gcs_s: _Seconds | None = None
    current_ned_m_s: tuple[_Speed, _Speed, _Speed] | None = None  # replaces the world's current
    teleport_ned_m: tuple[_Place, _Place, _Place] | None = None  # puts the vehicle there, at rest
    teleport_yaw_rad: Annotated[float, msgspec.Meta(ge=-7, le=7)] | None = None


__all__ += ["SimVehicleInject", "SimVehicleTruth"]


# -- the seabed world's dynamics (sim.world): grasp outcomes and test injections ---------------
class SimWorldEvent(Message):
    """``sim/world/event``: what the simulated world decided when the gripper closed or opened.

    kind ``grasp``: the gripper closed (``animal_id`` -1: nothing under it); ``success`` and
    ``probability`` from the contact model (sim/arm/contact.py) with the errors that fed it.
    ``basket``: the held animal dropped into the basket; ``release``: it fell on the seabed;
    ``moved``: a test moved an animal (``sim/world/cmd/inject``).
    ``stone`` / ``shell``: the gripper closed on a look-alike (a stone like an animal, an empty
    shell; ``lookalike_id`` indexes ``World.lookalikes``, ``species`` the species it looks
    like), ``success`` whether it came up in the gripper. ``basket`` and ``release`` of a held
    look-alike carry its ``lookalike_id`` (``animal_id`` -1): a look-alike in the basket is a
    non-animal placed.
    """

    kind: Literal["grasp", "basket", "release", "moved", "stone", "shell"]
    animal_id: int = -1
    lookalike_id: int = -1  # optional: set on events about a look-alike
    species: str = ""
    success: bool = False
    probability: float = 0.0
    position_error_m: float = 0.0  # what the contact model saw
    horizontal_error_m: float = 0.0  # gripper axis to the animal's centre
    vertical_error_m: float = 0.0  # palm beyond the band over the animal's top
    current_m_s: float = 0.0
    reason: str = ""
    north_m: float = 0.0
    east_m: float = 0.0


class SimWorldInject(Message, forbid_unknown_fields=True):
    """``sim/world/cmd/inject``: move one animal on the seabed (e.g. a target that drifts away
    while the vehicle approaches it) by ``offset_ne_m`` or to ``to_ne_m``."""

    animal_id: Annotated[int, msgspec.Meta(ge=0)]
    offset_ne_m: tuple[_Place, _Place] | None = None
    to_ne_m: tuple[_Place, _Place] | None = None


__all__ += ["SimWorldEvent", "SimWorldInject"]
