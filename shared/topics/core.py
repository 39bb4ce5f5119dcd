"""Topics every service has: health, logs, and the simulator's clock."""

from shared.messages import Clock, ClockAck, Health, HistoryRequest, HistorySample, Log
from shared.topics.table import Topic

TOPICS = [
    Topic(
        "{service}/health",
        Health,
        qos="log",
        rate_hz=1.0,
        publisher="every service",
        subscribers=("status", "logger", "sequencer", "teleop"),
        description="state, last error and counters of one service",
        access="report",
    ),
    Topic(
        "{service}/log",
        Log,
        qos="log",
        publisher="every service",
        subscribers=("logger", "teleop"),
        description="service log records (warnings and above, rate-limited)",
        access="report",
    ),
    Topic(
        "sim/clock",
        Clock,
        qos="telemetry",
        rate_hz=100.0,
        publisher="sim.clock",
        subscribers=("every service in sim time",),
        description="simulated time (like ROS /clock): in lockstep the service phase's ticks, "
        "else at a fixed wall rate",
        access="control",  # every sim-time service's clock
    ),
    Topic(
        "sim/clock/twins",
        Clock,
        qos="telemetry",
        rate_hz=200.0,
        publisher="sim.clock",
        subscribers=("the simulated twins (sim.*)",),
        description="lockstep: the sim phase's ticks (the twins step before the services)",
        access="control",
    ),
    Topic(
        "sim/clock/ack",
        ClockAck,
        qos="telemetry",
        rate_hz=20.0,
        publisher="every service in sim time (paced or lockstep clock)",
        subscribers=("sim.clock",),
        description="a service has done its work for a tick (lockstep) or handled the time (paced)",
        access="report",
    ),
    Topic(
        "launcher/history",
        HistoryRequest,
        kind="command",
        qos="command",
        reply=HistorySample,
        publisher="launcher",
        subscribers=("logger (after a restart)",),
        description="the last seconds of samples on seapick/<vehicle>/** (no video), one "
        "HistorySample reply each: a restarted logger writes what it missed",
        access="query",
    ),
]
