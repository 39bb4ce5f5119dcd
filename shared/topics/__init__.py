"""The topic table: every key seapick uses, its type, QoS class, rate and users.

It is data: ``TOPICS`` is the single list, assembled from one module per domain. The bus only
publishes, subscribes and serves ``Topic`` rows from it, and ``docs/topics.md`` is rendered
from it (a test fails when they drift apart).
"""

from __future__ import annotations

from shared.topics import arm, camera, core, logger, mission, sim, teleop, tether, vehicle
from shared.topics.table import Topic, alive_key, full_key

TOPICS: list[Topic] = [
    *core.TOPICS,
    *vehicle.TOPICS,
    *arm.TOPICS,
    *camera.TOPICS,
    *mission.TOPICS,
    *logger.TOPICS,
    *teleop.TOPICS,
    *tether.TOPICS,
    *sim.TOPICS,
]

_BY_KEY = {t.key: t for t in TOPICS}
if len(_BY_KEY) != len(TOPICS):
    raise RuntimeError("duplicate key in the topic table")


def topic(key: str) -> Topic:
    """The row for a relative key pattern, e.g. ``topic("vehicle/telemetry")``."""
    try:
        return _BY_KEY[key]
    except KeyError:
        raise KeyError(f"no topic {key!r} in the topic table (shared/topics)") from None


HEALTH = topic("{service}/health")
LOG = topic("{service}/log")
CLOCK = topic("sim/clock")
CLOCK_ACK = topic("sim/clock/ack")
CLOCK_TWINS = topic("sim/clock/twins")

__all__ = [
    "CLOCK",
    "CLOCK_ACK",
    "CLOCK_TWINS",
    "HEALTH",
    "LOG",
    "TOPICS",
    "Topic",
    "alive_key",
    "full_key",
    "topic",
]
