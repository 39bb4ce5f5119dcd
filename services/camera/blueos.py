"""The video as BlueOS's camera manager publishes it: ``video/<name>/stream`` (outside the
seapick key space), encoding ``application/cdr;foxglove.CompressedVideo``, so BlueOS's own
viewers and recorder (blueos-recorder: cdr/ros2msg in MCAP) read seapick's cameras.

The key is BlueOS's, not in the topic table: a router with seapick's ACL refuses it (default
deny); it is meant for BlueOS's zenohd on the vehicle.
"""

from __future__ import annotations

import zenoh

from shared.bus.qos import QOS
from shared.messages import CompressedVideo
from shared.messages.cdr import ENCODING, encode_video


def blueos_key(name: str) -> str:
    return f"video/{name}/stream"


class BlueOsVideo:
    def __init__(self, session: zenoh.Session, name: str) -> None:
        qos = QOS["video"]
        self.key = blueos_key(name)
        self._pub = session.declare_publisher(
            self.key,
            encoding=zenoh.Encoding(ENCODING),
            congestion_control=qos.congestion_control,
            priority=qos.priority,
            express=qos.express,
        )

    def publish(self, msg: CompressedVideo) -> None:
        self._pub.put(encode_video(msg))

    def close(self) -> None:
        self._pub.undeclare()
