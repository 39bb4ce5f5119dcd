"""manipulator: arm commands -> chamber pressures -> the pneumatic driver (docs/manipulator.md)."""

from shared.config import Params, param
from shared.frames import DEFAULT_MOUNTS, mount_params
from shared.kinematics.depth import DENSITY_RANGE_KG_M3
from shared.kinematics.trajectory import SPEED_RANGE_M_S
from shared.messages.arm import arm_channels_problem
from shared.runtime import Component

PARAMS = Params((
    param("port", str, "/tmp/seapick-{vehicle}-pneumatic",
          help="serial port of the pneumatic driver ({vehicle} is filled in), e.g. /dev/ttyUSB0"),
    param("baud", int, 115200, unit="baud",
          choices=(9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)),
    param("reconnect_s", float, 0.5, unit="s", min=0.05, max=10.0,
          help="retry period while the port cannot be opened"),
    param("hello_period_s", float, 0.2, unit="s", min=0.02, max=5.0,
          help="HELLO retry period while handshaking"),
    param("readback_timeout_s", float, 0.3, unit="s", min=0.05, max=5.0,
          help="no READBACK for this long: the link is lost (handshake again)"),
    param("control_hz", float, 60.0, unit="Hz", min=50.0, max=200.0,
          help="setpoint stream to the driver and Eq. 15 re-compensation rate"),
    param("state_hz", float, 25.0, unit="Hz", min=2.0, max=100.0, help="manipulator/state rate"),
    param("viz_hz", float, 5.0, unit="Hz", min=0.5, max=20.0,
          help="manipulator/scene and manipulator/tf rate (Foxglove)"),
    param("depth_max_age_s", float, 1.0, unit="s", min=0.1, max=10.0,
          help="older vehicle depth: hold the setpoints, refuse motion"),
    param("depth_margin_m", float, 0.25, unit="m", min=0.0, max=5.0,
          help="water depth kept in reserve when checking commands against the pressure limits "
               "(a 1 m/s ascent or descent over 0.25 s of depth lag)"),
    param("depth_lead_s", float, 0.08, unit="s", min=0.0, max=0.5,
          help="predict the depth this far ahead with the vehicle's depth rate (the driver's "
               "response time), so an ascent does not lag the compensation"),
    *mount_params("mount", DEFAULT_MOUNTS.arm_mount_m),
    param("water_density_kg_m3", float, 1025.0, unit="kg/m^3", min=DENSITY_RANGE_KG_M3[0],
          max=DENSITY_RANGE_KG_M3[1],
          help="water density for Eq. 15 (1025 sea water, 1000 a fresh-water tank)"),
    param("channels", list, [0, 1, 2, 3], item_type=int, validate=arm_channels_problem,
          help="driver channels of bending chambers 1-3 (both segments) and the elongation"),
    param("gripper_channel", int, 4, min=0, max=9, help="driver channel of the soft gripper"),
    param("default_speed_m_s", float, 0.03, unit="m/s", min=0.001, max=0.2,
          help="tip speed of a goto that gives none"),
    param("max_speed_m_s", float, 0.1, unit="m/s", min=SPEED_RANGE_M_S[0], max=SPEED_RANGE_M_S[1],
          help="fastest tip speed"),
    param("gripper_close_pa", float, 60000.0, unit="Pa", min=1000.0, max=300000.0,
          help="differential pressure that closes the gripper"),
    param("gripper_max_pa", float, 100000.0, unit="Pa", min=1000.0, max=300000.0,
          help="the gripper chamber's differential limit"),
    param("settle_tolerance_pa", float, 3000.0, unit="Pa", min=100.0, max=50000.0,
          help="arrived when every measured pressure is this close to its setpoint"),
    param("settle_timeout_s", float, 3.0, unit="s", min=0.1, max=60.0,
          help="report arrival (with a fault) if the pressures have not settled by then"),
    param("calibration", str, "",
          help="calibration TOML (default: the shipped one of the simulated arm)"),
    param("backbone_points", int, 8, min=2, max=64, help="backbone points per bending segment"),
    param("arm_on_tether_loss", str, "hold", choices=("hold", "vent"),
          help="when vehicle/tether says the tether is lost: stop and hold the pressures, or vent "
               "(lets go of a catch); goto/trajectory/gripper are refused until it is back"),
))  # fmt: skip

COMPONENT = Component(
    "manipulator",
    PARAMS,
    "services.manipulator.service:run",
    "soft arm: commands -> Eq. 15 compensated pressures -> pneumatic driver",
)
