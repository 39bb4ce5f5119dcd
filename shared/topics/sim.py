"""Topics of the sim domain: rows of the topic table (see shared/topics/table.py)."""

from shared.messages import (
    Accepted,
    ArmTruth,
    CameraCalibration,
    CompressedImage,
    CompressedVideo,
    PneumaticInject,
    PneumaticTruth,
    SimVehicleInject,
    SimVehicleTruth,
    SimWorldEvent,
    SimWorldInject,
    WorldState,
)
from shared.topics.table import Topic

TOPICS: list[Topic] = [
    # -- simulated cameras and the seabed world (sim/camera, sim/world) --------------------------
    Topic(
        "sim/camera/{camera}/frame",
        CompressedImage,
        qos="video",
        rate_hz=5.0,
        publisher="sim.camera",
        subscribers=("camera (source = sim)",),
        description="rendered JPEG frames of a simulated camera (the simulated hardware); "
        "the camera service republishes them as camera/<name>/image",
    ),
    Topic(
        "sim/camera/{camera}/video",
        CompressedVideo,
        qos="video",
        rate_hz=5.0,
        publisher="sim.camera",
        subscribers=("camera (source = sim)",),
        description="rendered frames as H.264 (codec = h264); the camera service passes them "
        "through as camera/<name>/video",
    ),
    Topic(
        "sim/camera/{camera}/calibration",
        CameraCalibration,
        qos="telemetry",
        rate_hz=1.0,
        publisher="sim.camera",
        subscribers=("camera (source = sim)",),
        description="the pinhole model the simulated camera renders with (the camera service "
        "publishes it as camera/<name>/calibration)",
    ),
    Topic(
        "sim/world/state",
        WorldState,
        qos="telemetry",
        rate_hz=2.0,
        publisher="sim.world",
        subscribers=("sim.camera", "seapick dive"),
        description="where each animal of the seeded world is: seabed, gripper or basket",
    ),
    # -- the simulated pneumatic driver and soft arm (sim/pneumatic, sim/arm) ------------------
    Topic(
        "sim/pneumatic/truth",
        PneumaticTruth,
        rate_hz=50.0,
        publisher="sim.pneumatic",
        subscribers=("sim.arm", "tests"),
        description="true channel pressures, accepted setpoints, watchdog and frame counters "
        "of the simulated driver",
    ),
    Topic(
        "sim/pneumatic/inject",
        PneumaticInject,
        kind="command",
        qos="command",
        reply=Accepted,
        access="control",
        publisher="sim.pneumatic",
        subscribers=("tests",),
        description="unplug or replug the simulated driver's serial port (removes/recreates the pty)",
    ),
    Topic(
        "sim/arm/truth",
        ArmTruth,
        rate_hz=50.0,
        publisher="sim.arm",
        subscribers=("sim.world", "seapick arm demo", "tests"),
        description="true tip and backbone of the simulated soft arm (arm_mount), chamber "
        "lengths, gripper closure",
    ),
    # -- the simulated vehicle (sim/vehicle) ----------------------------------------------------
    Topic(
        "sim/vehicle/truth",
        SimVehicleTruth,
        rate_hz=20.0,
        publisher="sim.vehicle",
        subscribers=("sim.camera", "sim.arm", "sim.world", "tests"),
        description="true pose, velocity, seabed and current of the simulated vehicle (sim only; "
        "the vehicle service reads MAVLink)",
    ),
    Topic(
        "sim/vehicle/cmd/inject",
        SimVehicleInject,
        kind="command",
        qos="command",
        reply=Accepted,
        access="control",
        publisher="sim.vehicle",
        subscribers=("tests", "mission failsafe tests"),
        description="inject a leak, a depth-sensor fault, an autopilot reboot, a GCS mute, a "
        "current or a teleport into the simulated vehicle",
    ),
    # -- the seabed world's dynamics (sim.world) --------------------------------------------------
    Topic(
        "sim/world/event",
        SimWorldEvent,
        qos="log",
        publisher="sim.world",
        subscribers=("tests", "bench"),
        description="the simulated world's decisions: grasp outcome (contact model, errors), "
        "animal into the basket or back on the seabed",
    ),
    Topic(
        "sim/world/cmd/inject",
        SimWorldInject,
        kind="command",
        qos="command",
        reply=Accepted,
        access="control",
        publisher="sim.world",
        subscribers=("tests",),
        description="move an animal on the seabed (a target drifting away)",
    ),
]
