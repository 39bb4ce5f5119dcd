"""sim.clock: publishes the simulated time that every service follows in simulation."""

from shared.config import Params, param
from shared.runtime import Component

PARAMS = Params(
    (
        param(
            "rate_hz",
            float,
            100.0,
            unit="Hz",
            min=10.0,
            max=1000.0,
            help="wall-clock rate of clock messages (services extrapolate between them)",
        ),
        param("start_paused", bool, False, help="start with time stopped"),
        param(
            "lockstep",
            bool,
            False,
            help="time moves on by tick_s only when every participant has done its work "
            "for the tick (docs/architecture.md); speed is then a ceiling",
        ),
        param(
            "tick_s",
            float,
            0.05,
            unit="s",
            min=0.001,
            max=0.05,
            help="lockstep: sim time per tick",
        ),
        param(
            "republish_s",
            float,
            0.5,
            unit="s",
            min=0.05,
            max=10.0,
            help="lockstep: wall time before a tick nobody finished is published again",
        ),
        param(
            "stall_warn_s",
            float,
            5.0,
            unit="s",
            min=0.5,
            max=600.0,
            help="lockstep: wall time a tick may wait before the clock reports who holds it",
        ),
        param(
            "pace",
            bool,
            False,
            help="time waits for the slowest service (each acknowledges the ticks it handled)",
        ),
        param(
            "max_lag_wall_s",
            float,
            0.25,
            unit="s",
            min=0.02,
            max=10.0,
            help="paced: how far (in wall time at the speed) time may run ahead of the slowest",
        ),
        param(
            "max_lag_s",
            float,
            1.5,
            unit="s",
            min=0.1,
            max=60.0,
            help="paced: and never more than this of sim time (at any speed)",
        ),
        param(
            "ack_timeout_s",
            float,
            1.0,
            unit="s",
            min=0.1,
            max=30.0,
            help="paced: a service silent this long (wall) no longer holds time back",
        ),
    )
)

COMPONENT = Component(
    "sim.clock",
    PARAMS,
    "sim.clock.publisher:run",
    "the simulator's clock (like ROS /clock)",
    sim_time=False,
)
