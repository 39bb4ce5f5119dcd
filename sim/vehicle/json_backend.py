"""sim.vehicle as ArduPilot SITL's JSON physics backend: the packet codec and the step (pure).

ArduSub SITL started with ``--model JSON`` sends one binary servo packet per physics step and
waits for the state as one line of JSON (ArduPilot's libraries/SITL/examples/JSON/readme.md).
This module is the pure part; json_link.py puts it on UDP.

Servo packet, little endian: ``uint16 magic`` (18458: 16 channels, 29569: 32), ``uint16
frame_rate`` (physics steps per second, SIM_RATE_HZ), ``uint32 frame_count``, ``uint16 pwm[N]``.

PWM to thrust, as ArduSub's FRAME_CONFIG 1 (BlueROV2 "vectored", AP_Motors6DOF) writes it:
servo channel i (1-based) carries motor i, ``pwm = 1500 + 400 * output`` with output in -1..1
(1100..1900 us); 0 (a channel SITL does not drive) or anything outside 1000..2000 is no thrust.
The firmware's mixing factors (forward, lateral, yaw, throttle) per motor are:

    motor 1 front-right   forward -1  lateral +1  yaw +1     (a positive output pushes the
    motor 2 front-left    forward -1  lateral -1  yaw -1      vehicle back and to starboard)
    motor 3 rear-right    forward +1  lateral +1  yaw -1
    motor 4 rear-left     forward +1  lateral -1  yaw +1
    motor 5 right vert.   throttle -1 roll +1                (a positive output pushes down)
    motor 6 left vert.    throttle -1 roll -1

so a positive output on motor i pushes the vehicle along (forward, lateral) of that row. The
twin's RovPhysics counts each thruster positive when it pushes the vehicle forward (1-4) or up
(5-6), so the backend hands it ``SIGNS[i] * output``; thrust magnitudes, lag, the 23 N / 18 N
asymmetry and everything else are RovPhysics' (the same hull, water, seabed and current).

The reply (compact JSON, no spaces: ArduPilot's parser is positional) carries ``timestamp``
(s of physics time, the lockstep), ``imu.gyro`` (body FRD rad/s), ``imu.accel_body`` (specific
force in body FRD, about -9.81 on z at rest), ``position`` and ``velocity`` (NED from the start
point), ``quaternion`` (w, x, y, z; body to NED) and ``rng_1`` (the downward rangefinder's
distance to the seabed, from its mount in shared.frames).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from shared.frames import DEFAULT_MOUNTS
from sim.vehicle.physics import GRAVITY, BodyState, Hull, RovPhysics
from sim.vehicle.simulator import Environment, sample_environment, uniform_environment

MAGIC_16 = 18458
MAGIC_32 = 29569
_HEADER = struct.Struct("<HHI")
_CHANNELS = {MAGIC_16: 16, MAGIC_32: 32}
PWM_NEUTRAL_US = 1500
PWM_SPAN_US = 400  # ArduSub: pwm = 1500 + 400 * output (MOT_PWM_MIN/MAX 1100/1900)
MOTORS = 6
# ArduSub's FRAME_CONFIG 1 mixing factors per motor: (roll, forward, lateral, yaw, throttle).
VECTORED_FACTORS = (
    (0.0, -1.0, 1.0, 1.0, 0.0),
    (0.0, -1.0, -1.0, -1.0, 0.0),
    (0.0, 1.0, 1.0, -1.0, 0.0),
    (0.0, 1.0, -1.0, 1.0, 0.0),
    (1.0, 0.0, 0.0, 0.0, -1.0),
    (-1.0, 0.0, 0.0, 0.0, -1.0),
)
# ArduSub motor output -> RovPhysics thruster command (see the module docstring).
SIGNS = (-1.0, -1.0, 1.0, 1.0, -1.0, -1.0)
MAX_STEP_S = 0.1  # a longer step is refused: SITL never asks for one (>= 10 Hz)


class PacketError(ValueError):
    """A datagram that is not a SITL servo packet (the message says what is wrong)."""


@dataclass(frozen=True)
class ServoPacket:
    frame_rate: int
    frame_count: int
    pwm: tuple[int, ...]


def decode_servos(data: bytes) -> ServoPacket:
    """A SITL servo packet; PacketError names what is wrong with anything else."""
    if len(data) < _HEADER.size:
        raise PacketError(f"servo packet of {len(data)} bytes: shorter than its 8-byte header")
    magic, rate, count = _HEADER.unpack_from(data)
    channels = _CHANNELS.get(magic)
    if channels is None:
        raise PacketError(f"servo packet magic {magic}: expected {MAGIC_16} or {MAGIC_32}")
    size = _HEADER.size + 2 * channels
    if len(data) != size:
        raise PacketError(
            f"servo packet of {len(data)} bytes: magic {magic} means {channels} channels, "
            f"{size} bytes"
        )
    if rate == 0:
        raise PacketError("servo packet with frame_rate 0")
    return ServoPacket(rate, count, struct.unpack_from(f"<{channels}H", data, _HEADER.size))


def encode_servos(packet: ServoPacket) -> bytes:
    """The bytes SITL sends for ``packet`` (16 or 32 channels): for tests and tools."""
    n = len(packet.pwm)
    magic = {16: MAGIC_16, 32: MAGIC_32}.get(n)
    if magic is None:
        raise PacketError(f"a servo packet has 16 or 32 channels, got {n}")
    return _HEADER.pack(magic, packet.frame_rate, packet.frame_count) + struct.pack(
        f"<{n}H", *packet.pwm
    )


def motor_outputs(pwm: tuple[int, ...] | list[int]) -> list[float]:
    """ArduSub's six motor outputs (-1..1) from the servo channels 1..6."""
    out = []
    for us in pwm[:MOTORS]:
        if 1000 < us < 2000:
            out.append(min(max((us - PWM_NEUTRAL_US) / PWM_SPAN_US, -1.0), 1.0))
        else:
            out.append(0.0)
    out.extend([0.0] * (MOTORS - len(out)))
    return out


def thruster_commands(pwm: tuple[int, ...] | list[int]) -> list[float]:
    """RovPhysics' six thruster commands (positive: forward for 1-4, up for 5-6) from PWM."""
    return [s * u for s, u in zip(SIGNS, motor_outputs(pwm), strict=True)]


@dataclass(frozen=True)
class FdmState:
    """What the backend answers one servo packet with (SI, NED / body FRD)."""

    timestamp_s: float
    gyro_rad_s: tuple[float, float, float]
    accel_body_m_s2: tuple[float, float, float]
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]  # w, x, y, z
    rangefinder_m: float

    def to_json(self) -> dict:
        return {
            "timestamp": self.timestamp_s,
            "imu": {"gyro": list(self.gyro_rad_s), "accel_body": list(self.accel_body_m_s2)},
            "position": list(self.position_ned_m),
            "velocity": list(self.velocity_ned_m_s),
            "quaternion": list(self.quaternion),
            "rng_1": self.rangefinder_m,
        }


def encode_state(state: FdmState) -> bytes:
    """One line of compact JSON (SITL's parser needs no space after ':' and ',').

    The same text as ``json.dumps(state.to_json(), separators=(",", ":"))``, formatted
    directly: it is sent up to a few thousand times a second, and this is 4x faster.
    """
    g, a, p, v, q = (
        state.gyro_rad_s,
        state.accel_body_m_s2,
        state.position_ned_m,
        state.velocity_ned_m_s,
        state.quaternion,
    )
    return (
        f'{{"timestamp":{state.timestamp_s!r},"imu":{{"gyro":[{g[0]!r},{g[1]!r},{g[2]!r}],'
        f'"accel_body":[{a[0]!r},{a[1]!r},{a[2]!r}]}},"position":[{p[0]!r},{p[1]!r},{p[2]!r}],'
        f'"velocity":[{v[0]!r},{v[1]!r},{v[2]!r}],"quaternion":[{q[0]!r},{q[1]!r},{q[2]!r},'
        f'{q[3]!r}],"rng_1":{state.rangefinder_m!r}}}\n'
    ).encode()


class JsonPhysics:
    """The twin's RovPhysics driven by SITL's PWM: ``step(pwm, dt) -> FdmState``.

    Time is the sum of the steps asked for (the lockstep: nothing here reads a clock). The
    environment (current, seabed under the vehicle) is sampled every ``environment_period_s``
    of that time, as VehicleSim does.
    """

    def __init__(
        self,
        hull: Hull | None = None,
        start: BodyState | None = None,
        environment: Environment | None = None,
        environment_period_s: float = 0.1,
        rangefinder_down_m: float = DEFAULT_MOUNTS.rangefinder_m[2],
        rangefinder_max_m: float = 50.0,
    ) -> None:
        self.physics = RovPhysics(hull, start or BodyState(down_m=0.15))
        self.environment = environment or uniform_environment()
        self.environment_period_s = environment_period_s
        self.rangefinder_down_m = rangefinder_down_m
        self.rangefinder_max_m = rangefinder_max_m
        self.current_override: tuple[float, float, float] | None = None
        self.steps = 0
        self.commands = [0.0] * MOTORS
        self._t_base, self._rate_steps, self._dt = 0.0, 0, 0.0
        self._next_environment = 0.0
        self._sample_environment()

    @property
    def t(self) -> float:
        """Physics time (s) since the start: the JSON timestamp."""
        return self._t_base + self._rate_steps * self._dt

    def _sample_environment(self) -> None:
        sample_environment(self.physics, self.environment, self.t, self.current_override)
        self._next_environment = self.t + self.environment_period_s

    def set_current(self, current_ned: tuple[float, float, float] | None) -> None:
        """Replace the world's current (None: the world's again)."""
        self.current_override = current_ned
        self._sample_environment()

    def altitude_m(self) -> float:
        """base_link's origin above the seabed (vertical)."""
        return self.physics.seabed_depth_m - self.physics.state.down_m

    def step(self, pwm: tuple[int, ...] | list[int], dt: float) -> FdmState:
        """Advance by ``dt`` with these servo outputs; the state SITL is to see."""
        if not (math.isfinite(dt) and 0.0 < dt <= MAX_STEP_S):
            raise ValueError(f"step of {dt!r} s: expected 0 < dt <= {MAX_STEP_S} s")
        if dt != self._dt:  # keep time exact while the rate is steady: base + n * dt
            self._t_base, self._rate_steps, self._dt = self.t, 0, dt
        if self.t >= self._next_environment - 1e-12:
            self._sample_environment()
        v0 = self.physics.state.velocity_ned()
        self.commands = thruster_commands(pwm)
        self.physics.step(dt, self.commands)
        self._rate_steps += 1
        self.steps += 1
        return self.state(v0, dt)

    def state(self, v0: tuple[float, float, float] | None = None, dt: float = 0.0) -> FdmState:
        """The present state; the acceleration is (v - v0) / dt (zero without a step)."""
        s = self.physics.state
        v = s.velocity_ned()
        if v0 is None or dt <= 0.0:
            an = ae = ad = 0.0
        else:
            an, ae, ad = ((v[i] - v0[i]) / dt for i in range(3))
        # Specific force: acceleration minus gravity, rotated into body FRD (yaw only).
        c, sn = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        fx, fy, fz = c * an + sn * ae, -sn * an + c * ae, ad - GRAVITY
        half = 0.5 * s.yaw_rad
        seabed_below_mount = self.altitude_m() - self.rangefinder_down_m
        return FdmState(
            timestamp_s=self.t,
            gyro_rad_s=(0.0, 0.0, s.yaw_rate_rad_s),
            accel_body_m_s2=(fx, fy, fz),
            position_ned_m=(s.north_m, s.east_m, s.down_m),
            velocity_ned_m_s=v,
            quaternion=(math.cos(half), 0.0, 0.0, math.sin(half)),
            rangefinder_m=min(max(seabed_below_mount, 0.0), self.rangefinder_max_m),
        )
