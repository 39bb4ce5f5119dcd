"""The simulated vehicle as one pure object: physics + sensors + ArduSub, stepped at a fixed dt.

``VehicleSim.step_to(t)`` advances the simulation to sim time ``t`` in fixed steps; the
MAVLink layer reads ``sim.autopilot`` and the sensors, and the component publishes the truth.
Injections (leak, depth-sensor fault, autopilot reboot, current, teleport) are methods. The
environment (water current, seabed depth) comes from the seeded world of sim/world, sampled at
a lower rate: it changes slowly and costs more to evaluate than a physics step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from sim.vehicle.autopilot import Autopilot
from sim.vehicle.params import ParamStore
from sim.vehicle.physics import BodyState, Hull, RovPhysics
from sim.vehicle.sensors import Sensors, SensorSpec

# (north, east, down, elapsed s) -> (current NED m/s, seabed depth m under that point)
Environment = Callable[[float, float, float, float], tuple[tuple[float, float, float], float]]


def uniform_environment(
    current_ned: tuple[float, float, float] = (0.0, 0.0, 0.0), seabed_depth_m: float = 10.0
) -> Environment:
    """A constant current over a flat seabed (tests, benchmarks)."""
    return lambda n, e, d, t: (current_ned, seabed_depth_m)


def world_environment(world) -> Environment:  # world: sim.world.World
    """The current and seabed of a seeded sim.world World."""

    def sample(n: float, e: float, d: float, t: float) -> tuple[tuple[float, float, float], float]:
        seabed = float(world.seabed_depth_m(n, e))
        v = world.current.velocity_ned_mps(n, e, d, t, seabed)
        return (float(v[0]), float(v[1]), float(v[2])), seabed

    return sample


def sample_environment(
    physics: RovPhysics,
    environment: Environment,
    elapsed_s: float,
    current_override: tuple[float, float, float] | None = None,
) -> None:
    """Give ``physics`` the current and seabed under it now (the override replaces the current)."""
    s = physics.state
    current, seabed = environment(s.north_m, s.east_m, s.down_m, elapsed_s)
    physics.set_environment(current if current_override is None else current_override, seabed)


@dataclass(frozen=True)
class SimSettings:
    physics_rate_hz: float = 100.0
    environment_rate_hz: float = 10.0
    seed: int = 0
    sensor_noise: bool = True
    start_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.15)
    start_yaw_rad: float = 0.0
    ahrs_init_s: float = 1.0
    pilot_input_failsafe: bool = False
    hull: Hull = field(default_factory=Hull)
    sensors: SensorSpec = field(default_factory=SensorSpec)


class VehicleSim:
    def __init__(
        self,
        t0: float,
        settings: SimSettings | None = None,
        environment: Environment | None = None,
        params: ParamStore | None = None,
    ) -> None:
        self.settings = st = settings or SimSettings()
        self.environment = environment or uniform_environment()
        self.params = params or ParamStore()
        self.dt = 1.0 / st.physics_rate_hz
        self.t0 = t0
        self.steps = 0
        n, e, d = st.start_ned_m
        self.physics = RovPhysics(
            st.hull, BodyState(north_m=n, east_m=e, down_m=d, yaw_rad=st.start_yaw_rad)
        )
        self.sensors = Sensors(st.sensors, st.seed, st.sensor_noise, self.params["BATT_CAPACITY"])
        self.leak = False
        self.autopilot: Autopilot | None = self._boot(t0)
        self.reboots = 0
        self.offline_until: float | None = None
        self.current_override: tuple[float, float, float] | None = None
        self._env_every = max(1, round(st.physics_rate_hz / st.environment_rate_hz))
        self._sample_environment()

    @property
    def t(self) -> float:
        return self.t0 + self.steps * self.dt

    @property
    def elapsed_s(self) -> float:
        return self.steps * self.dt

    def _boot(self, t: float) -> Autopilot:
        st = self.settings
        ap = Autopilot(self.params, t, st.ahrs_init_s, st.pilot_input_failsafe)
        ap.set_leak(self.leak)
        return ap

    def _sample_environment(self) -> None:
        sample_environment(self.physics, self.environment, self.elapsed_s, self.current_override)

    # -- stepping ----------------------------------------------------------------------------
    def step(self) -> None:
        if self.steps % self._env_every == 0:
            self._sample_environment()
        readings = self.sensors.read(self.physics, self.dt)
        ap = self.autopilot
        outputs = ap.update(self.t, self.dt, readings) if ap is not None else _IDLE
        self.physics.step(self.dt, outputs)
        self.steps += 1
        if self.offline_until is not None and self.t >= self.offline_until:
            self.offline_until = None
            self.autopilot = self._boot(self.t)

    def step_to(self, t: float, max_steps: int = 100_000) -> int:
        """Advance to sim time ``t`` (never backwards); returns the steps taken."""
        n = min(max(int(math.floor((t - self.t) / self.dt + 1e-9)), 0), max_steps)
        for _ in range(n):
            self.step()
        return n

    def skip_to(self, t: float) -> float:
        """Jump the clock to ``t`` without simulating (a stalled process); returns the skip."""
        n = max(int((t - self.t) / self.dt), 0)
        self.steps += n
        return n * self.dt

    # -- injections --------------------------------------------------------------------------
    def reboot(self, offline_s: float) -> None:
        """The autopilot stops (motors off, no MAVLink) for ``offline_s``, then boots afresh."""
        self.autopilot = None
        self.reboots += 1
        self.offline_until = self.t + max(offline_s, self.dt)

    def set_leak(self, leak: bool) -> None:
        self.leak = leak
        if self.autopilot is not None:
            self.autopilot.set_leak(leak)

    def set_depth_sensor_fault(self, fault: bool) -> None:
        self.sensors.depth_fault = fault

    def set_current(self, current_ned: tuple[float, float, float] | None) -> None:
        self.current_override = current_ned
        self._sample_environment()

    def teleport(
        self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None
    ) -> None:
        s = self.physics.state
        s.north_m, s.east_m, s.down_m = north_m, east_m, down_m
        if yaw_rad is not None:
            s.yaw_rad = yaw_rad
        s.surge_m_s = s.sway_m_s = s.heave_m_s = s.yaw_rate_rad_s = 0.0
        self._sample_environment()

    # -- truth -------------------------------------------------------------------------------
    def altitude_m(self) -> float:
        """Vertical distance from base_link's origin down to the seabed."""
        return self.physics.seabed_depth_m - self.physics.state.down_m


_IDLE = [0.0] * 6
