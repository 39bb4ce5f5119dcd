"""Topics of the teleop domain: the control lease and the surface stations' status.

``{station}`` is a surface station's id (the teleop ``station`` param, default the host name).
Manual motion itself goes to the vehicle's ``vehicle/manual`` (shared/topics/vehicle.py).
"""

from shared.messages.teleop import LeaseReply, LeaseRequest, LeaseState, TeleopStatus
from shared.topics.table import Topic

TOPICS: list[Topic] = [
    Topic(
        "teleop/lease",
        LeaseState,
        qos="telemetry",
        rate_hz=2.0,
        publisher="teleop (the holder)",
        subscribers=("teleop", "vehicle", "logger"),
        description="who holds the control lease (the only station that streams "
        "vehicle/manual), its epoch and the previous holder",
        access="pilot",
    ),
    Topic(
        "teleop/{station}/status",
        TeleopStatus,
        qos="log",
        rate_hz=2.0,
        publisher="teleop",
        subscribers=("teleop", "logger"),
        description="one surface station: lease, vehicle/arm mode, input device, gain, "
        "camera, last manual input and arm target",
    ),
    Topic(
        "teleop/{station}/lease",
        LeaseRequest,
        kind="command",
        qos="command",
        reply=LeaseReply,
        publisher="teleop",
        subscribers=("teleop", "seapick teleop lease"),
        description="take (this station takes control), handover (the holder gives it to the "
        "requester) or release the control lease",
        access="pilot",
    ),
]
