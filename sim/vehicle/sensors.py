"""The simulated vehicle's sensors and battery (pure, deterministic for a seed).

What the autopilot would read on the paper's ROV: the Bar30 external pressure sensor, the
compass and gyro, a DVL (bottom velocity, dead-reckoned into a local position, as a Water
Linked A50 gives ArduSub), a downward Ping echosounder (altitude above the seabed from the
mount in shared.frames) and the battery monitor. Noise is Gaussian with small sigmas, drawn in
numpy blocks from a seeded generator, so a run is repeatable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.frames import DEFAULT_MOUNTS
from sim.vehicle.physics import GRAVITY, RovPhysics

ATMOSPHERE_PA = 101325.0
BATTERY_PERIOD_S = 0.1


class Noise:
    """Rows of standard normal samples (one row per physics step) from a seeded generator,
    drawn 4096 rows at a time."""

    def __init__(self, seed: int, enabled: bool = True, width: int = 10) -> None:
        self._rng = np.random.default_rng(seed)
        self._enabled = enabled
        self._width = width
        self._rows: list[list[float]] = []
        self._zero = [0.0] * width

    def row(self) -> list[float]:
        if not self._enabled:
            return self._zero
        if not self._rows:
            self._rows = self._rng.standard_normal((4096, self._width)).tolist()
        return self._rows.pop()


@dataclass
class Readings:
    """One sample of every sensor (SI; ``None`` when a sensor has no valid reading)."""

    pressure_pa: float = ATMOSPHERE_PA
    water_temperature_c: float = 15.0
    depth_sensor_ok: bool = True
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    climb_m_s: float = 0.0  # inertial vertical speed, up positive
    dvl_lock: bool = False
    dvl_velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dvl_position_ne: tuple[float, float] = (0.0, 0.0)  # dead-reckoned from the dive start
    range_m: float = 0.0  # downward echosounder: the reading, limited to 0..max range
    range_valid: bool = False  # within the echosounder's min..max range
    battery_v: float = 16.0
    battery_a: float = 0.0
    battery_consumed_mah: float = 0.0
    battery_remaining_pct: int = 100


@dataclass(frozen=True)
class SensorSpec:
    water_density_kg_m3: float = 1025.0
    water_temperature_c: float = 15.0
    range_min_m: float = 0.3  # Ping echosounder
    range_max_m: float = 50.0
    dvl_fitted: bool = True  # False: a vehicle without a DVL (no local position at all)
    dvl_max_altitude_m: float = 50.0  # bottom lock (A50)
    dvl_min_altitude_m: float = 0.05
    pressure_sigma_pa: float = 20.0  # Bar30 resolution ~0.2 mbar (2 mm of water)
    yaw_sigma_rad: float = 0.002
    rate_sigma_rad_s: float = 0.002
    attitude_sigma_rad: float = 0.002
    dvl_sigma_m_s: float = 0.003
    dvl_scale_error: float = 0.002
    range_sigma_m: float = 0.01
    battery_cells: int = 4
    battery_ohm: float = 0.03
    idle_current_a: float = 0.6
    thruster_full_current_a: float = 8.0  # one thruster at full thrust


class Sensors:
    """Samples the sensors from the true state each physics step (``read``)."""

    def __init__(
        self,
        spec: SensorSpec | None = None,
        seed: int = 0,
        noise: bool = True,
        capacity_mah: float = 9000.0,
    ) -> None:
        self.spec = spec or SensorSpec()
        self.noise = Noise(seed, noise)
        self.capacity_mah = capacity_mah
        self.depth_fault = False  # injected: the pressure sensor stops answering
        self.readings = Readings(water_temperature_c=self.spec.water_temperature_c)
        self._dvl_ne = [0.0, 0.0]
        self._consumed_mah = 0.0
        self._mount_down_m = DEFAULT_MOUNTS.rangefinder_m[2]
        self._battery_dt = 0.0

    def read(self, physics: RovPhysics, dt: float) -> Readings:
        sp, r = self.spec, self.readings
        z = self.noise.row()
        s = physics.state
        depth = s.down_m
        r.depth_sensor_ok = not self.depth_fault
        r.pressure_pa = (
            ATMOSPHERE_PA
            + sp.water_density_kg_m3 * GRAVITY * max(depth, 0.0)
            + sp.pressure_sigma_pa * z[0]
        )
        r.roll_rad = sp.attitude_sigma_rad * z[1]
        r.pitch_rad = sp.attitude_sigma_rad * z[2]
        r.yaw_rad = math.remainder(s.yaw_rad + sp.yaw_sigma_rad * z[3], math.tau)
        r.yaw_rate_rad_s = s.yaw_rate_rad_s + sp.rate_sigma_rad_s * z[4]
        r.climb_m_s = -s.heave_m_s + sp.dvl_sigma_m_s * z[5]

        altitude = physics.seabed_depth_m - depth - self._mount_down_m
        r.dvl_lock = sp.dvl_fitted and sp.dvl_min_altitude_m <= altitude <= sp.dvl_max_altitude_m
        if r.dvl_lock:
            vn, ve, vd = s.velocity_ned()
            k, sigma = 1.0 + sp.dvl_scale_error, sp.dvl_sigma_m_s
            r.dvl_velocity_ned = (
                k * vn + sigma * z[6],
                k * ve + sigma * z[7],
                k * vd + sigma * z[8],
            )
            self._dvl_ne[0] += r.dvl_velocity_ned[0] * dt
            self._dvl_ne[1] += r.dvl_velocity_ned[1] * dt
            r.dvl_position_ne = (self._dvl_ne[0], self._dvl_ne[1])
        r.range_valid = sp.range_min_m <= altitude <= sp.range_max_m
        r.range_m = min(max(altitude + sp.range_sigma_m * z[9], 0.0), sp.range_max_m)
        self._battery_dt += dt
        if self._battery_dt >= BATTERY_PERIOD_S:  # the battery changes slowly: sample at 10 Hz
            self._battery(physics, self._battery_dt)
            self._battery_dt = 0.0
        return r

    def _battery(self, physics: RovPhysics, dt: float) -> None:
        sp, r = self.spec, self.readings
        full = physics.hull.thrust_forward_n
        amps = sp.idle_current_a + sp.thruster_full_current_a * sum(
            (abs(f) / full) ** 1.5 for f in physics.thrust_n
        )
        self._consumed_mah += amps * dt / 3.6
        soc = max(1.0 - self._consumed_mah / self.capacity_mah, 0.0)
        r.battery_a = amps
        r.battery_consumed_mah = self._consumed_mah
        r.battery_remaining_pct = int(round(100 * soc))
        r.battery_v = sp.battery_cells * (3.5 + 0.7 * soc) - amps * sp.battery_ohm
