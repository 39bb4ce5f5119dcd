"""sim.arm's adapter: true channel pressures (sim/pneumatic/truth) and the vehicle's depth in,
the arm's true pose (sim/arm/truth) out.

The arm's depth is the vehicle's reported depth plus the mount's offset below it; until a
depth arrives the arm is taken to be at the surface.
"""

from __future__ import annotations

import numpy as np

from shared.bus import Bus
from shared.clock import Clock
from shared.config import Config
from shared.kinematics import default_calibration
from shared.messages import ArmTruth, PneumaticTruth, VehicleTelemetry
from shared.runtime import Health
from shared.topics import topic
from sim.arm.model import TrueArm, gripper_closure

PNEUMATIC = topic("sim/pneumatic/truth")
TRUTH = topic("sim/arm/truth")
TELEMETRY = topic("vehicle/telemetry")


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
    latest: dict[str, object] = {"pressures": np.zeros(10), "depth": 0.0}

    def on_pressures(msg: PneumaticTruth) -> None:
        if len(msg.pressures_pa) == 10:
            latest["pressures"] = np.asarray(msg.pressures_pa, float)

    def on_telemetry(msg: VehicleTelemetry) -> None:
        if msg.depth_m is not None:
            latest["depth"] = max(msg.depth_m + config.mount_depth_offset_m, 0.0)

    bus.subscribe(PNEUMATIC, on_pressures, latest=True)
    bus.subscribe(TELEMETRY, on_telemetry, latest=True)
    health.ok()
    async for _ in clock.every(1.0 / config.rate_hz):
        depth = float(latest["depth"])
        diff = arm.differential_pa(latest["pressures"][index], depth)
        lengths = arm.lengths(diff[:4])
        closure = gripper_closure(float(diff[4]), config.gripper_close_pa)
        bus.publish(TRUTH, ArmTruth(
            stamp_ns=clock.now_ns(), tip_m=arm.tip(lengths).tolist(),
            backbone_m=arm.backbone(lengths, config.backbone_points).tolist(),
            chamber_lengths_m=lengths.tolist(), differential_pa=diff.tolist(), depth_m=depth,
            gripper_closure=closure, gripper_closed=closure >= 0.9,
        ))  # fmt: skip
        health.count("truth")
