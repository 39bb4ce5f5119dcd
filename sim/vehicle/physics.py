"""Rigid-body physics of the paper's 4-DOF ROV (surge, sway, heave, yaw): pure, no I/O.

The vehicle (600 x 500 x 300 mm; mass, drag and thrusters those of ArduPilot's SITL submarine,
SIM_Submarine, so that the twin flies like the firmware in SITL) has quadratic damping on its
velocity through the water (added mass and linear damping are supported, zero by default),
slight positive buoyancy that fades as the hull breaks the surface, a yaw moment from the
current (Munk moment plus an off-centre centre of pressure), and six thrusters in ArduSub's
"vectored" frame: four horizontal ones at the corners at 45 degrees and two vertical ones.
Roll and pitch are passively stable and not modelled.

State is in ``ned`` (position, heading) and ``base_link`` (FRD body velocities). The step is
semi-implicit Euler with the damping treated implicitly, so it stays stable at any rate the
config allows.

The step is scalar float arithmetic on purpose: the state has 8 numbers and numpy's per-call
overhead (~1 us) exceeds the arithmetic, so numpy makes this step ~5x slower (13 us against
2.5 us per step, measured on a 2-core machine). tests/bench/vehicle.py prints the figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.80665


# ArduPilot's SITL vehicle model for ArduSub (libraries/SITL/SIM_Submarine.{h,cpp}), whose
# constants the hull takes so that the twin flies like the firmware in SITL (issue 16):
SITL_WATER_DENSITY_KG_M3 = 1023.6
SITL_SPHERE_RADIUS_M = 0.2  # its "equivalent sphere" (drag area, inertia)
_SITL_SPHERE_MASS_KG = 4.0 / 3.0 * math.pi * SITL_SPHERE_RADIUS_M**3 * 500.0  # 16.76 kg
# drag area: pi/4 * (3 V / 4)^(2/3), V the sphere's volume: 0.0674 m^2
_SITL_DRAG_AREA_M2 = math.pi / 4 * (SITL_SPHERE_RADIUS_M**3 * math.pi) ** (2.0 / 3.0)
_SITL_DRAG_CD = (1.4, 1.8, 2.0)  # surge, sway, heave
_SITL_QUAD = tuple(0.5 * SITL_WATER_DENSITY_KG_M3 * _SITL_DRAG_AREA_M2 * cd for cd in _SITL_DRAG_CD)
# its rotational drag: Cd 1.05 times the area times 1000/2 times the sphere radius (N m s^2)
_SITL_YAW_QUAD = 1.05 * _SITL_DRAG_AREA_M2 * 1000.0 / 2 * SITL_SPHERE_RADIUS_M


@dataclass(frozen=True)
class Hull:
    """Physical constants of the vehicle (SI).

    The size is the paper's ROV (600 x 500 x 300 mm); mass, drag, inertia and thrusters are
    ArduPilot's SITL submarine (SIM_Submarine): 10.5 kg, quadratic drag 0.5 rho A Cd on an
    equivalent sphere (A = 0.067 m^2, Cd 1.4 / 1.8 / 2.0), no added mass, T200 thrusters of
    51.48 N at full command with a quadratic curve and an ESC dead band of +-25 us. The paper
    gives no hydrodynamic coefficients; these make the twin fly like the firmware's own model.
    """

    mass_kg: float = 10.5  # SIM_Submarine's "weight": thrust and drag accelerate this mass
    length_m: float = 0.6
    width_m: float = 0.5
    height_m: float = 0.3
    added_mass_kg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # surge, sway, heave
    # SIM_Submarine: a 0.2 m sphere of 16.76 kg, I = 2 m r^2 / 5
    inertia_z_kg_m2: float = 2.0 * _SITL_SPHERE_MASS_KG * SITL_SPHERE_RADIUS_M**2 / 5.0
    added_inertia_z_kg_m2: float = 0.0
    # Damping on the velocity relative to the water: F = -(lin + quad |v|) v, per axis
    # (surge, sway, heave in N s/m and N s^2/m^2; yaw in N m s and N m s^2). SIM_Submarine has
    # only the quadratic part; a little linear (skin-friction) damping lets the hull come to
    # rest (afloat, it would bob for minutes on quadratic drag alone) and costs < 5 % of speed.
    linear_damping: tuple[float, float, float, float] = (2.0, 2.0, 2.0, 0.2)
    quadratic_damping: tuple[float, float, float, float] = (*_SITL_QUAD, _SITL_YAW_QUAD)
    buoyancy_n: float = 1.0  # net upward force when fully submerged (SIM_BUOYANCY: 1 N)
    cop_offset_m: float = 0.02  # centre of pressure ahead of the centre: sway drag yaws it
    thrust_forward_n: float = 51.48  # per thruster, full forward command (SIM_Submarine)
    thrust_reverse_n: float = 51.48  # per thruster, full reverse command
    thrust_exponent: float = 2.0  # thrust = full * |u|^exponent (SIM_Submarine: quadratic)
    thrust_dead_band: float = 0.0625  # |u| below this gives no thrust (ESC: 1475..1525 us)
    thruster_time_constant_s: float = 0.05
    # SIM_Submarine's vectored factors: each horizontal thruster pushes its full thrust along
    # both surge and sway (factors +-1, not cos 45 degrees) and yaws at 0.25 m
    horizontal_factor: float = 1.0
    thruster_mount_radius_m: float = 0.25
    water_density_kg_m3: float = 1025.0
    friction: float = 0.5  # Coulomb friction coefficient on the seabed (sand: ~0.5)
    skid_height_m: float = 0.0  # landing skids / legs below the hull (0: it rests on its belly)
    contact_radius_m: float = 0.2  # friction's lever against yawing on the seabed

    @property
    def max_surge_force_n(self) -> float:
        return 4 * self.horizontal_factor * self.thrust_forward_n

    def thrust_n(self, command: float) -> float:
        """A thruster's steady force for a command in -1..1 (forward/up positive)."""
        a = abs(command)
        if a < self.thrust_dead_band:
            return 0.0
        full = self.thrust_forward_n if command >= 0.0 else -self.thrust_reverse_n
        return full * min(a, 1.0) ** self.thrust_exponent


# Horizontal thruster i pushes along (c, s) at (x, y): motor order as ArduSub's vectored frame
# (1 front-right, 2 front-left, 3 rear-right, 4 rear-left, 5-6 vertical).
_SWAY_SIGN = (-1.0, 1.0, 1.0, -1.0)
_YAW_SIGN = (-1.0, 1.0, -1.0, 1.0)


@dataclass
class BodyState:
    """Position and heading in ``ned``, velocities in ``base_link`` (FRD)."""

    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    yaw_rad: float = 0.0
    surge_m_s: float = 0.0
    sway_m_s: float = 0.0
    heave_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0

    def velocity_ned(self) -> tuple[float, float, float]:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return (
            c * self.surge_m_s - s * self.sway_m_s,
            s * self.surge_m_s + c * self.sway_m_s,
            self.heave_m_s,
        )


class RovPhysics:
    """The vehicle in the water. ``step(dt, commands)`` advances it by one fixed step.

    ``commands`` are the six thruster commands in -1..1 (ArduSub's motor outputs); the
    environment (water current in NED, seabed depth under the vehicle) is set with
    ``set_environment`` and held until changed.
    """

    def __init__(self, hull: Hull | None = None, state: BodyState | None = None) -> None:
        self.hull = h = hull or Hull()
        self.state = state or BodyState()
        self.thrust_n = [0.0] * 6  # each thruster's present force (lagging its command)
        self.current_ned = (0.0, 0.0, 0.0)
        self.seabed_depth_m = math.inf
        self.contact = False  # resting on the seabed
        self._m = (
            h.mass_kg + h.added_mass_kg[0],
            h.mass_kg + h.added_mass_kg[1],
            h.mass_kg + h.added_mass_kg[2],
            h.inertia_z_kg_m2 + h.added_inertia_z_kg_m2,
        )
        self._weight = h.mass_kg * GRAVITY
        self._arm = h.thruster_mount_radius_m
        self._munk = h.added_mass_kg[1] - h.added_mass_kg[0]
        self._lag_dt, self._lag = 0.0, 0.0  # thruster lag factor, cached for the step's dt

    def set_environment(
        self, current_ned: tuple[float, float, float], seabed_depth_m: float
    ) -> None:
        self.current_ned = current_ned
        self.seabed_depth_m = seabed_depth_m

    def submerged_fraction(self) -> float:
        half = self.hull.height_m / 2
        return min(max((self.state.down_m + half) / self.hull.height_m, 0.0), 1.0)

    def _friction(
        self, dt: float, press_n: float, u: float, v: float, r: float
    ) -> tuple[float, float, float]:
        """Stick or slide: the impulse that would stop the hull this step (its virtual masses
        times the velocities the free step gave) against the friction's limit
        ``mu * N * dt``. Within it the hull stays put (static friction); beyond it it slides,
        slowed by that limit (kinetic friction, the same coefficient). Yaw likewise, with the
        friction acting at ``contact_radius_m``."""
        h = self.hull
        m_u, m_v, _, m_r = self._m
        limit = h.friction * press_n * dt
        px, py = m_u * u, m_v * v
        p = math.hypot(px, py)
        if p <= limit:
            u = v = 0.0
        else:
            keep = 1.0 - limit / p
            u, v = u * keep, v * keep
        pr = abs(m_r * r)
        r = 0.0 if pr <= limit * h.contact_radius_m else r * (1.0 - limit * h.contact_radius_m / pr)
        return u, v, r

    def holding_force_n(self, down_thrust_n: float) -> float:
        """The friction (N) that holds the landed hull with this much downward thrust: mu times
        its weight in water plus the thrust."""
        h = self.hull
        return h.friction * max(down_thrust_n - h.buoyancy_n, 0.0)

    def step(self, dt: float, commands: list[float]) -> None:
        h, s, f = self.hull, self.state, self.thrust_n
        if dt != self._lag_dt:
            self._lag_dt, self._lag = dt, 1.0 - math.exp(-dt / h.thruster_time_constant_s)
        lag, thrust, k = self._lag, h.thrust_n, h.horizontal_factor
        for i, u in enumerate(commands):
            f[i] += (thrust(u) - f[i]) * lag
        fx = k * (f[0] + f[1] + f[2] + f[3])
        fy = k * (-f[0] + f[1] + f[2] - f[3])
        mz = self._arm * (-f[0] + f[1] - f[2] + f[3])
        # Weight down, buoyancy up; buoyancy fades as the hull leaves the water.
        submerged = min(max((s.down_m + h.height_m / 2) / h.height_m, 0.0), 1.0)
        fz = -(f[4] + f[5]) + self._weight - (self._weight + h.buoyancy_n) * submerged

        c, sn = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        cn, ce, cd = self.current_ned
        cu, cv = c * cn + sn * ce, -sn * cn + c * ce  # current in base_link
        ur, vr, wr = s.surge_m_s - cu, s.sway_m_s - cv, s.heave_m_s - cd
        m_u, m_v, m_w, m_r = self._m
        lin, quad = h.linear_damping, h.quadratic_damping
        # Coriolis of the rigid body + added mass, and the current's yaw moments.
        fx += m_v * s.sway_m_s * s.yaw_rate_rad_s
        fy -= m_u * s.surge_m_s * s.yaw_rate_rad_s
        sway_drag = -(lin[1] + quad[1] * abs(vr)) * vr
        mz += self._munk * ur * vr + h.cop_offset_m * sway_drag

        ur = (ur + dt * fx / m_u) / (1.0 + dt * (lin[0] + quad[0] * abs(ur)) / m_u)
        vr = (vr + dt * fy / m_v) / (1.0 + dt * (lin[1] + quad[1] * abs(vr)) / m_v)
        wr = (wr + dt * fz / m_w) / (1.0 + dt * (lin[2] + quad[2] * abs(wr)) / m_w)
        r = s.yaw_rate_rad_s
        r = (r + dt * mz / m_r) / (1.0 + dt * (lin[3] + quad[3] * abs(r)) / m_r)
        u, v, w = ur + cu, vr + cv, wr + cd

        if self.contact:  # Coulomb friction on the seabed, from the force pressing it down
            u, v, r = self._friction(dt, max(fz, 0.0), u, v, r)

        s.surge_m_s, s.sway_m_s, s.heave_m_s, s.yaw_rate_rad_s = u, v, w, r
        s.north_m += dt * (c * u - sn * v)
        s.east_m += dt * (sn * u + c * v)
        s.down_m += dt * w
        s.yaw_rad = math.remainder(s.yaw_rad + dt * r, math.tau)
        lowest = self.seabed_depth_m - h.height_m / 2 - h.skid_height_m
        self.contact = s.down_m >= lowest
        if self.contact:  # the hull rests on the seabed: it cannot go through
            s.down_m = lowest
            s.heave_m_s = min(s.heave_m_s, 0.0)
