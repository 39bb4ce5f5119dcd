"""What the renderer needs from the bus, checked and converted (pure): the vehicle's true pose,
the arm's true shape and the animals' places. Bad input raises ValueError naming the field."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shared.messages import ArmTruth, SimVehicleTruth, WorldState
from sim.camera.geometry import VehiclePose
from sim.camera.parts import ArmView
from sim.world import DynamicState, World

# Before any truth arrives: where sim.vehicle starts (at the surface over the dive start).
START_POSE = VehiclePose(north_m=0.0, east_m=0.0, depth_m=0.15)


def vehicle_pose(msg: SimVehicleTruth) -> VehiclePose:
    if len(msg.position_ned_m) != 3:
        raise ValueError(
            f"sim/vehicle/truth position_ned_m needs 3 values, got {len(msg.position_ned_m)}"
        )
    n, e, d = (float(v) for v in msg.position_ned_m)
    values = {
        "position_ned_m": (n, e, d),
        "roll_rad": msg.roll_rad,
        "pitch_rad": msg.pitch_rad,
        "yaw_rad": msg.yaw_rad,
        "seabed_depth_m": msg.seabed_depth_m,
    }
    for name, v in values.items():
        if not all(math.isfinite(x) for x in np.atleast_1d(v)):
            raise ValueError(f"sim/vehicle/truth {name} is not finite: {v}")
    seabed = float(msg.seabed_depth_m) if msg.seabed_depth_m > 0 else None
    return VehiclePose(
        north_m=n,
        east_m=e,
        depth_m=d,
        roll_rad=float(msg.roll_rad),
        pitch_rad=float(msg.pitch_rad),
        yaw_rad=float(msg.yaw_rad),
        seabed_depth_m=seabed,
    )


def arm_view(msg: ArmTruth) -> ArmView | None:
    """The arm as drawn, or None when the message carries no backbone."""
    if not msg.backbone_m:
        return None
    try:
        pts = np.asarray(msg.backbone_m, float)
    except ValueError:
        raise ValueError("sim/arm/truth backbone_m is not a list of [x, y, z] points") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"sim/arm/truth backbone_m must be (n, 3) points, got shape {pts.shape}")
    return ArmView.from_arm_frame(pts, 1.0 - float(np.clip(msg.gripper_closure, 0.0, 1.0)))


@dataclass
class Scene:
    """The newest inputs; the renderer draws whatever is here."""

    world: World
    pose: VehiclePose = START_POSE
    arm: ArmView | None = field(default_factory=ArmView.rest)
    state: DynamicState | None = None
    pose_stamp_ns: int = 0  # 0: no truth yet

    def __post_init__(self) -> None:
        if self.state is None:
            self.state = DynamicState(self.world)

    def on_state(self, msg: WorldState) -> None:
        self.state = DynamicState.from_message(self.world, msg)
