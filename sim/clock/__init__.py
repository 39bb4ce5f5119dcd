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
    )
)

COMPONENT = Component(
    "sim.clock",
    PARAMS,
    "sim.clock.publisher:run",
    "the simulator's clock (like ROS /clock)",
    sim_time=False,
)
