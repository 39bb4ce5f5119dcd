"""sim.arm's adapter: true channel pressures (sim/pneumatic/truth) and the vehicle's depth in,
the arm's true pose (sim/arm/truth) out. The water flowing past the arm (the simulated
vehicle's current less its velocity) bends the soft arm along the flow (sim/arm/contact.py's
cantilever); the truth's tip and backbone include that deflection.

The arm's true depth is its tip's (as the manipulator compensates for): the simulated
vehicle's depth (sim/vehicle/truth) plus the mount + tip offset turned by its attitude while
that is published; without a simulated vehicle (a lab bench, the demo, tests) the reported
depth and attitude (vehicle/telemetry; level when not valid). The tip is the one of the
previous step (it moves little in a step). Until a depth arrives the arm is taken to be at the
surface.
"""

from __future__ import annotations

import numpy as np

from shared.bus import Bus
from shared.clock import Clock
from shared.config import Config
from shared.frames import rot_zyx
from shared.kinematics import default_calibration
from shared.kinematics.depth import tip_depth_m
from shared.messages import ArmTruth, PneumaticTruth, SimVehicleTruth, VehicleTelemetry
from shared.runtime import Health
from shared.topics import topic
from sim.arm.contact import drag_offset_arm_m
from sim.arm.model import TrueArm, gripper_closure

PNEUMATIC = topic("sim/pneumatic/truth")
TRUTH = topic("sim/arm/truth")
TELEMETRY = topic("vehicle/telemetry")
VEHICLE_TRUTH = topic("sim/vehicle/truth")
TRUTH_FRESH_S = 1.0  # sim/vehicle/truth older than this: fall back to the telemetry (auto)


def flow_arm_m_s(msg: SimVehicleTruth) -> tuple[float, float]:
    """The horizontal water velocity past the arm (the current at the vehicle less its own
    velocity) in the arm frame (x forward, y port), m/s."""
    rel = np.asarray(msg.current_ned_m_s, float)[:3] - np.asarray(msg.velocity_ned_m_s, float)[:3]
    rel[2] = 0.0
    body = rot_zyx(msg.roll_rad, msg.pitch_rad, msg.yaw_rad).T @ rel  # FRD
    return float(body[0]), float(-body[1])  # arm: y to port


class ArmDepth:
    """The true depth (m, >= 0) of the arm's tip, or of its mount, from whichever source is
    configured and alive."""

    def __init__(self, source: str, mount_m: tuple[float, float, float]) -> None:
        self.source, self.mount = source, np.asarray(mount_m, float)
        # (depth, roll, pitch) and, for the truth, when it was received
        self.truth: tuple[float, float, float, float] | None = None
        self.flow: tuple[float, float] = (0.0, 0.0)
        self.telemetry: tuple[float, float, float] | None = None

    def on_truth(self, msg: SimVehicleTruth, now_s: float) -> None:
        self.truth = (msg.depth_m, msg.roll_rad, msg.pitch_rad, now_s)
        if len(msg.current_ned_m_s) == 3 and len(msg.velocity_ned_m_s) == 3:
            self.flow = flow_arm_m_s(msg)

    def flow_m_s(self, now_s: float) -> tuple[float, float]:
        """The flow past the arm (arm frame) while the simulated vehicle's truth is fresh."""
        fresh = self.truth is not None and now_s - self.truth[3] <= TRUTH_FRESH_S
        return self.flow if fresh else (0.0, 0.0)

    def on_telemetry(self, msg: VehicleTelemetry) -> None:
        if msg.depth_m is not None:
            level = not msg.attitude_valid
            roll, pitch = (0.0, 0.0) if level else (msg.roll_rad, msg.pitch_rad)
            self.telemetry = (msg.depth_m, roll, pitch)

    def depth_m(self, now_s: float, tip_arm_m=(0.0, 0.0, 0.0)) -> float:
        """The depth of the tip at ``tip_arm_m`` (arm_mount frame; 0: of the mount)."""
        fresh = self.truth is not None and now_s - self.truth[3] <= TRUTH_FRESH_S
        if self.source == "sim" or (self.source == "auto" and fresh):
            state = self.truth[:3] if self.truth is not None else None
        else:
            state = self.telemetry
        if state is None:
            return 0.0
        depth, roll, pitch = state
        return max(float(tip_depth_m(depth, roll, pitch, self.mount, tip_arm_m)), 0.0)


def check_channels(channels: list[int], gripper: int) -> None:
    used = [*channels, gripper]
    if len(channels) != 4 or len(set(used)) != 5 or not all(0 <= c <= 9 for c in used):
        raise ValueError(
            f"channels must be 4 distinct driver channels 0..9 and the gripper another one; "
            f"got channels={channels}, gripper_channel={gripper}"
        )


async def run(config: Config, bus: Bus, clock: Clock, health: Health) -> None:
    check_channels(config.channels, config.gripper_channel)
    arm = TrueArm(default_calibration(), gain_error=tuple(config.gain_error),
                  hysteresis_pa=config.hysteresis_pa,
                  hysteresis_fraction=config.hysteresis_fraction,
                  water_density_kg_m3=config.water_density_kg_m3)  # fmt: skip
    index = np.array([*config.channels, config.gripper_channel])
    offset = np.asarray(config.tip_offset_m, float)  # the true arm off its model (a bad mount)
    latest = {"pressures": np.zeros(10)}
    depths = ArmDepth(config.depth_source, (config.mount_x_m, config.mount_y_m, config.mount_z_m))

    def on_pressures(msg: PneumaticTruth) -> None:
        if len(msg.pressures_pa) == 10:
            latest["pressures"] = np.asarray(msg.pressures_pa, float)

    bus.subscribe(PNEUMATIC, on_pressures, latest=True)
    bus.subscribe(TELEMETRY, depths.on_telemetry, latest=True)
    bus.subscribe(VEHICLE_TRUTH, lambda m: depths.on_truth(m, clock.now()), latest=True)
    health.ok()
    drawn: tuple[np.ndarray, list, tuple] = (np.full(4, -1.0), [], (0.0, 0.0))  # re-drawn on change
    tip = arm.tip(arm.lengths(np.zeros(4)))  # at rest until the first step
    async for _ in clock.every(1.0 / config.rate_hz):
        depth = depths.depth_m(clock.now(), tip)
        diff = arm.differential_pa(latest["pressures"][index], depth)
        lengths = arm.lengths(diff[:4])
        tip = arm.tip(lengths)
        flow = depths.flow_m_s(clock.now())  # the current bends the soft arm
        if np.max(np.abs(lengths - drawn[0])) > 1e-5 or flow != drawn[2]:
            bent = drag_offset_arm_m(arm.backbone(lengths, config.backbone_points), flow)
            drawn = (lengths, bent.tolist(), flow)
        closure = gripper_closure(float(diff[4]), config.gripper_close_pa)
        bus.publish(TRUTH, ArmTruth(
            stamp_ns=clock.now_ns(), tip_m=(drag_offset_arm_m(tip, flow) + offset).tolist(),
            backbone_m=(np.asarray(drawn[1]) + offset).tolist(),
            chamber_lengths_m=lengths.tolist(), differential_pa=diff.tolist(), depth_m=depth,
            gripper_closure=closure, gripper_closed=closure >= 0.9,
        ))  # fmt: skip
        health.count("truth")
