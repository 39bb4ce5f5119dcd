"""sim.arm: the soft arm, simulated: true pressures -> true chamber lengths -> true tip pose.

Also a library: :mod:`sim.arm.model` (the "true" calibration with gain error and hysteresis) and
:mod:`sim.arm.contact` (the gripper's grasp model, for the simulated world and missions).
"""

from shared.config import Params, param
from shared.frames import DEFAULT_MOUNTS, mount_params
from shared.messages.arm import arm_channels_problem
from shared.runtime import Component

PARAMS = Params((
    param("rate_hz", float, 50.0, unit="Hz", min=5.0, max=200.0, help="rate of sim/arm/truth"),
    param("channels", list, [0, 1, 2, 3], item_type=int, validate=arm_channels_problem,
          help="driver channels of bending chambers 1-3 and the elongation chamber"),
    param("gripper_channel", int, 4, min=0, max=9, help="driver channel of the gripper"),
    param("gain_error", list, [0.06, -0.02, 0.06, -0.04], item_type=float,
          validate=lambda v: None if len(v) == 4 and all(-0.5 < g < 0.5 for g in v)
          else f"expected 4 gain errors in -0.5..0.5, got {v}",
          help="true/model pressure gain error of bending chambers 1-3 and the elongation"),
    param("hysteresis_pa", float, 300.0, unit="Pa", min=0.0, max=20000.0,
          help="constant part of the chambers' pressure hysteresis half-width (backlash)"),
    param("hysteresis_fraction", float, 0.03, min=0.0, max=0.5,
          help="part of the hysteresis half-width proportional to the pressure"),
    param("gripper_close_pa", float, 50000.0, unit="Pa", min=1000.0, max=300000.0,
          help="differential pressure at which the gripper is fully closed"),
    param("depth_source", str, "auto", choices=("auto", "sim", "telemetry"),
          help="the arm's true depth from sim/vehicle/truth (sim), vehicle/telemetry, or auto: "
               "the simulated vehicle's truth while it is published, else the telemetry"),
    *mount_params("mount", DEFAULT_MOUNTS.arm_mount_m),
    param("water_density_kg_m3", float, 1025.0, unit="kg/m^3", min=990.0, max=1050.0,
          help="density of the water around the arm"),
    param("tip_offset_m", list, [0.0, 0.0, 0.0], item_type=float,
          validate=lambda v: None if len(v) == 3 and all(abs(c) <= 0.1 for c in v)
          else f"expected 3 offsets within 0.1 m, got {v}",
          help="the true arm's offset from its model (arm_mount x, y, z, m): a mis-measured "
               "mount; what the camera sees and the world grasps with, not what the model says"),
    param("backbone_points", int, 8, min=2, max=64, help="backbone points per bending segment"),
))  # fmt: skip

COMPONENT = Component(
    "sim.arm",
    PARAMS,
    "sim.arm.service:run",
    "the soft arm's true pose from the simulated driver's true pressures",
)
