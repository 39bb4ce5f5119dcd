"""Topics of the sim domain: rows of the topic table (see shared/topics/table.py)."""

from shared.messages import CompressedImage, WorldState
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
        "sim/world/state",
        WorldState,
        qos="telemetry",
        rate_hz=2.0,
        publisher="sim.world",
        subscribers=("sim.camera",),
        description="where each animal of the seeded world is: seabed, gripper or basket",
    ),
]
