"""Topics of the tether domain: the surface heartbeat and the vehicle's tether state.

``{station}`` is a surface station's id (teleop's ``station`` param). See docs/vehicle.md,
"Tether loss".
"""

from shared.messages.tether import SurfaceHeartbeat, TetherState
from shared.topics.table import Topic

TOPICS: list[Topic] = [
    Topic(
        "teleop/{station}/heartbeat",
        SurfaceHeartbeat,
        qos="telemetry",
        rate_hz=2.0,
        publisher="teleop",
        subscribers=("vehicle", "logger"),
        description="a surface station is alive: without one for tether_timeout_s the vehicle "
        "counts the tether as lost",
        access="pilot",  # a forged one would hide a lost tether from the vehicle
    ),
    Topic(
        "vehicle/tether",
        TetherState,
        qos="telemetry",
        rate_hz=2.0,
        publisher="vehicle",
        subscribers=("manipulator", "logger"),
        description="the tether as the vehicle sees it (waiting, linked, lost), the tether-loss "
        "policy's action (none, hold, surface) and whether GCS heartbeats still go to ArduSub",
    ),
]
