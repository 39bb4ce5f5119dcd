"""The manipulator's controller (pure): commands, depth and link in, 10 channel setpoints out.

Every control tick (>= 50 Hz) it advances the motion and compensates every setpoint with the
paper's Eq. 15 at the depth of the arm's tip (the vehicle's depth, predicted ``depth_lead_s``
ahead with its depth rate, plus the mount + tip offset rotated by the vehicle's roll and pitch:
``shared.kinematics.depth.tip_depth_m``): ``gauge = p0 + rho g h_tip``. Safety rules, in order:

- driver link not connected: abort, vent (every channel 0) and stay vented until a command;
- depth older than ``depth_max_age_s`` (or none yet): abort the motion and hold the setpoints
  exactly as last sent (they are not re-compensated with a depth we no longer know);
- commands are checked against the limits with a margin of ``depth_margin_m`` of water
  (a 1 m/s ascent or descent during the depth's lag), so between two depth updates no chamber's
  differential pressure passes its limit and no channel passes 500 kPa; the differential is
  checked where it is largest, at the arm's shallowest end (mount or tip), every point of the
  path at its own depth;
- should a descent still push a channel past 500 kPa, it is capped there (less differential:
  the arm relaxes towards rest) and the motion is aborted, with the fault reported;
- a final guard clips every output to 0..500 kPa and to the water head at the arm's
  shallowest end plus the chamber's differential limit (it never binds when the rules above hold; it is tested that it doesn't).

Motion commands are refused with the reason while the link is down or the depth stale.
Completion is reported as :class:`Event` s (the service answers ``wait=True`` requests with them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.manipulator.motion import Motion, Planner
from shared.kinematics import DepthCompensation, PressureLimitError, UnreachableError
from shared.kinematics.depth import G0, tip_depth_m

N_CHANNELS = 10


class Refused(Exception):
    """A command the controller will not carry out; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


@dataclass(frozen=True)
class ControllerConfig:
    arm_channels: tuple[int, int, int, int] = (0, 1, 2, 3)
    gripper_channel: int = 4
    control_period_s: float = 1.0 / 60.0
    depth_max_age_s: float = 1.0
    mount_m: tuple[float, float, float] = (0.20, 0.0, 0.15)  # arm mount in base_link (FRD)
    water_density_kg_m3: float = 1025.0
    channel_max_pa: float = 500e3
    differential_max_pa: tuple[float, float, float, float] = (150e3, 150e3, 150e3, 150e3)
    depth_margin_m: float = 0.25
    depth_lead_s: float = 0.08  # predict the depth this far ahead: the driver's response time
    max_depth_rate_m_s: float = 3.0  # a reported vertical speed above this is not believed
    default_speed_m_s: float = 0.03
    max_speed_m_s: float = 0.1
    gripper_close_pa: float = 60e3
    gripper_max_pa: float = 100e3
    settle_tolerance_pa: float = 3e3
    settle_timeout_s: float = 3.0

    def __post_init__(self) -> None:
        used = [*self.arm_channels, self.gripper_channel]
        if (
            len(self.arm_channels) != 4
            or len(set(used)) != 5
            or not all(0 <= c < N_CHANNELS for c in used)
        ):
            raise ValueError(
                "arm channels must be 4 distinct driver channels 0..9 and the gripper another "
                f"one; got {list(self.arm_channels)} and {self.gripper_channel}"
            )
        if self.gripper_close_pa > self.gripper_max_pa:
            raise ValueError("gripper_close_pa must not exceed gripper_max_pa")

    @property
    def margin_pa(self) -> float:
        return self.water_density_kg_m3 * G0 * self.depth_margin_m

    def acceptance(self) -> DepthCompensation:
        """Eq. 15 with the limits reduced by the depth margin: what commands are checked with."""
        m = self.margin_pa
        return DepthCompensation(self.water_density_kg_m3, G0, self.channel_max_pa - m,
                                 tuple(d - m for d in self.differential_max_pa))  # fmt: skip


@dataclass(frozen=True)
class Event:
    command_id: int
    ok: bool
    detail: str


@dataclass
class ArmController:
    cfg: ControllerConfig
    planner: Planner
    mode: str = "vented"  # vented | moving | settling | at_target | holding
    p0: np.ndarray | None = None  # arm differential setpoints (4), None when vented
    gripper_p0: float | None = None
    gripper_mode: str = "open"  # open | opening | closing | closed
    point_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    target_m: np.ndarray | None = None
    motion: Motion | None = None
    motion_start_s: float = 0.0
    command_id: int = 0
    gripper_command_id: int = 0
    gauge_pa: np.ndarray = field(default_factory=lambda: np.zeros(N_CHANNELS))
    vehicle_depth_m: float | None = None
    depth_stamp_s: float | None = None
    depth_rate_m_s: float = 0.0
    roll_rad: float = 0.0  # the vehicle's attitude with that depth (0: level or not known)
    pitch_rad: float = 0.0
    link: str = "disconnected"
    measured_pa: np.ndarray | None = None
    measured_at_s: float = -1.0
    faults: dict[str, str] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    _ids: int = 0
    _now_s: float = 0.0
    _settle_since_s: float = 0.0
    _gripper_settle_since_s: float | None = None

    def __post_init__(self) -> None:
        self.point_m = self.planner.rest_point_m.copy()
        self._arm = np.array(self.cfg.arm_channels)
        self._rho_g = self.cfg.water_density_kg_m3 * G0

    # -- inputs ------------------------------------------------------------------------------
    def set_depth(
        self,
        vehicle_depth_m: float | None,
        stamp_s: float,
        rate_m_s: float | None = None,
        roll_rad: float | None = None,
        pitch_rad: float | None = None,
    ) -> None:
        """The vehicle's depth (m, positive down) at ``stamp_s`` and, if known, its rate (m/s,
        positive descending), which predicts the depth between samples, and its roll and pitch
        (rad; None: level), which turn the mount + tip offset."""
        if vehicle_depth_m is None or not np.isfinite(vehicle_depth_m):
            return
        if self.depth_stamp_s is not None and stamp_s < self.depth_stamp_s:
            return  # older than what we have (out of order): ignore
        self.vehicle_depth_m, self.depth_stamp_s = float(vehicle_depth_m), stamp_s
        ok = (
            rate_m_s is not None
            and np.isfinite(rate_m_s)
            and abs(rate_m_s) <= self.cfg.max_depth_rate_m_s
        )
        self.depth_rate_m_s = float(rate_m_s) if ok else 0.0
        self.roll_rad, self.pitch_rad = _angle(roll_rad), _angle(pitch_rad)

    def set_link(self, state: str) -> None:
        """The driver link's state; anything but ``connected`` vents at once."""
        self.link = state
        if state != "connected" and (self.mode != "vented" or self.gripper_p0 is not None):
            self.vent(f"driver link {state}")
            self.gauge_pa = np.zeros(N_CHANNELS)

    def set_measured(self, pressures_pa, now_s: float) -> None:
        self.measured_pa = np.asarray(pressures_pa, float)
        self.measured_at_s = now_s

    # -- derived -----------------------------------------------------------------------------
    def _vehicle_depth_now_m(self) -> float:
        """The vehicle's depth predicted ``depth_lead_s`` ahead with the reported rate (so the
        valves' lag does not turn a steady ascent into a differential error)."""
        if self.vehicle_depth_m is None or self.depth_stamp_s is None:
            return 0.0
        ahead = min(max(self._now_s - self.depth_stamp_s, 0.0), self.cfg.depth_max_age_s)
        return self.vehicle_depth_m + self.depth_rate_m_s * (ahead + self.cfg.depth_lead_s)

    def depths_m(self, points_m) -> tuple[np.ndarray, np.ndarray]:
        """For tip points (..., 3, arm_mount): the tip's depth (what Eq. 15 compensates for)
        and the depth of the arm's shallowest end, mount or tip (where the chambers'
        differential pressure is largest), both >= 0. No depth yet: as at the surface."""
        if self.vehicle_depth_m is None:
            zeros = np.zeros(np.shape(points_m)[:-1])
            return zeros, zeros
        d, mount = self._vehicle_depth_now_m(), self.cfg.mount_m
        tip = tip_depth_m(d, self.roll_rad, self.pitch_rad, mount, points_m)
        top = np.minimum(tip, tip_depth_m(d, self.roll_rad, self.pitch_rad, mount))
        return np.maximum(tip, 0.0), np.maximum(top, 0.0)

    @property
    def arm_depth_m(self) -> float:
        """The depth (m, >= 0) of the arm's tip now (at the setpoint ``point_m``)."""
        return float(self.depths_m(self.point_m)[0])

    @property
    def head_pa(self) -> float:
        return self._rho_g * self.arm_depth_m

    @property
    def top_head_pa(self) -> float:
        """The water head at the arm's shallowest end (mount or tip) now."""
        return self._rho_g * float(self.depths_m(self.point_m)[1])

    def depth_age_s(self, now_s: float) -> float | None:
        return None if self.depth_stamp_s is None else max(now_s - self.depth_stamp_s, 0.0)

    def depth_problem(self, now_s: float) -> str:
        age = self.depth_age_s(now_s)
        if age is None:
            return "no depth from the vehicle yet"
        if age > self.cfg.depth_max_age_s:
            return f"vehicle depth is {age:.1f} s old (more than {self.cfg.depth_max_age_s:g} s)"
        return ""

    def refusal(self, now_s: float) -> str:
        """Why new motion is refused now ("" when it is allowed)."""
        if self.link != "connected":
            return f"driver link {self.link}: motion refused until it is back"
        problem = self.depth_problem(now_s)
        return f"{problem}: holding, motion refused" if problem else ""

    # -- commands ----------------------------------------------------------------------------
    def _check_allowed(self, now_s: float) -> None:
        self._now_s = now_s
        reason = self.refusal(now_s)
        if reason:
            raise Refused(reason)

    def _speed(self, speed_m_s: float) -> float:
        speed = speed_m_s or self.cfg.default_speed_m_s
        if not 0 < speed <= self.cfg.max_speed_m_s:
            raise Refused(f"speed {speed:g} m/s outside 0..{self.cfg.max_speed_m_s:g} m/s")
        return speed

    def goto(self, point_m, speed_m_s: float, now_s: float) -> tuple[int, Motion]:
        self._check_allowed(now_s)
        speed = self._speed(speed_m_s)
        motion = self._plan(
            lambda: self._checked(self.planner.line(self.point_m, point_m, speed, self.arm_depth_m))
        )
        return self._start(motion, now_s), motion

    def trajectory(
        self,
        kind: str,
        points_m,
        speed_m_s: float,
        now_s: float,
        *,
        spacing_m: float,
        center_xy_m=(0.0, 0.0),
        clockwise: bool = False,
        approach_speed_m_s: float = 0.0,
    ) -> tuple[int, Motion]:
        self._check_allowed(now_s)
        speed = self._speed(speed_m_s)
        approach = self._speed(approach_speed_m_s or speed)
        motion = self._plan(lambda: self._checked(self.planner.path(
            kind, points_m, speed, self.arm_depth_m, start_m=self.point_m, spacing_m=spacing_m,
            approach_speed_m_s=approach, center_xy_m=center_xy_m, clockwise=clockwise)))  # fmt: skip
        return self._start(motion, now_s), motion

    def _checked(self, motion: Motion) -> Motion:
        """Every sample of a planned motion against the limits at its own tip depth: channel
        ``p0 + rho g h_tip``, and the differential at the arm's shallowest end, ``p0`` plus the
        head between it and the tip (raises PressureLimitError)."""
        tip, top = self.depths_m(motion.points_m)
        spread = (self._rho_g * (tip - top))[:, None]
        self.planner.compensation.compensate(motion.differential_pa + spread, top)
        return motion

    def _plan(self, make) -> Motion:
        try:
            return make()
        except PressureLimitError as exc:
            raise Refused(
                f"{exc} (the limits checked are the driver's {self.cfg.channel_max_pa / 1e3:.0f} kPa "
                f"and the chambers' differential maximum, less {self.cfg.margin_pa / 1e3:.1f} kPa "
                f"kept for depth changes)"
            ) from None
        except (UnreachableError, ValueError) as exc:
            raise Refused(str(exc)) from None

    def gripper(self, close: bool, now_s: float) -> int:
        self._check_allowed(now_s)
        p0 = self.cfg.gripper_close_pa if close else 0.0
        gauge = p0 + self.head_pa
        limit = self.cfg.channel_max_pa - self.cfg.margin_pa
        if gauge > limit:
            raise Refused(
                f"gripper needs {gauge / 1e3:.1f} kPa at {self.arm_depth_m:.1f} m depth, "
                f"above the {limit / 1e3:.1f} kPa allowed (500 kPa less the depth margin)"
            )
        self._ids += 1
        if self.gripper_command_id and self._gripper_settle_since_s is not None:
            self._emit(self.gripper_command_id, False, f"superseded by command {self._ids}")
        self.gripper_command_id = self._ids
        if self.p0 is None:  # leave the vented state: the arm holds its rest pose
            self.p0 = np.zeros(4)
            self.mode = "holding"
        self.gripper_p0 = p0
        self.gripper_mode = "closing" if close else "opening"
        self._gripper_settle_since_s = now_s
        return self._ids

    def stop(self, reason: str = "") -> int:
        self._abort(f"stopped{': ' + reason if reason else ''}")
        if self.mode != "vented":
            self.mode = "holding"
        return self.command_id

    def vent(self, reason: str = "") -> int:
        why = f"vented{': ' + reason if reason else ''}"
        self._abort(why)
        self._abort_gripper(why)
        self.mode, self.p0, self.gripper_p0 = "vented", None, None
        self.gauge_pa = np.zeros(N_CHANNELS)  # what a vented arm is sent: a state says so at once
        self.gripper_mode = "open"
        self.point_m = self.planner.rest_point_m.copy()
        return self.command_id

    def _start(self, motion: Motion, now_s: float) -> int:
        self._ids += 1
        self._abort(f"superseded by command {self._ids}")
        self.command_id = self._ids
        self.motion, self.motion_start_s = motion, now_s
        self.target_m = motion.target_m.copy()
        self.mode = "moving"
        if self.p0 is None:
            self.p0 = np.zeros(4)
        self.faults.pop("settle", None)
        self.tick(now_s)  # the first setpoint goes out with the reply
        return self.command_id

    def _abort(self, reason: str) -> None:
        if self.mode in ("moving", "settling"):
            self._emit(self.command_id, False, reason)
            self.mode = "holding"
        self.motion = None

    def _abort_gripper(self, reason: str) -> None:
        if self._gripper_settle_since_s is not None:
            self._emit(self.gripper_command_id, False, reason)
            self._gripper_settle_since_s = None

    def _emit(self, command_id: int, ok: bool, detail: str) -> None:
        self.events.append(Event(command_id, ok, detail))

    def take_events(self) -> list[Event]:
        out, self.events = self.events, []
        return out

    def progress_at(self, now_s: float) -> tuple[str, float]:
        """(phase, 0..1) of the current motion."""
        m = self.motion
        if m is None:
            return "", (1.0 if self.mode in ("settling", "at_target") else 0.0)
        t = now_s - self.motion_start_s
        phase = "approach" if t < m.path_start_s else "path"
        return phase, min(max(t / m.duration_s, 0.0), 1.0) if m.duration_s > 0 else 1.0

    # -- time --------------------------------------------------------------------------------
    def tick(self, now_s: float) -> np.ndarray:
        """The 10 channel setpoints (gauge, Pa) to send now."""
        self._now_s = now_s
        if self.link != "connected":
            if self.mode != "vented" or self.gripper_p0 is not None:
                self.vent(f"driver link {self.link}")
            self.gauge_pa = np.zeros(N_CHANNELS)
            return self.gauge_pa
        problem = self.depth_problem(now_s)
        if problem:
            self.faults["depth"] = problem
            if self.mode in ("moving", "settling"):
                self._abort(f"{problem}: holding")
            self._abort_gripper(f"{problem}: holding")
            return self.gauge_pa  # hold exactly what was sent
        self.faults.pop("depth", None)
        if self.motion is not None:
            t = now_s - self.motion_start_s + self.cfg.control_period_s  # where to be next tick
            self.point_m, self.p0 = self.motion.sample(t)
            if t >= self.motion.duration_s:
                self.motion, self.mode, self._settle_since_s = None, "settling", now_s
        self.gauge_pa = self._compensate()
        self._check_settled(now_s)
        return self.gauge_pa

    def _compensate(self) -> np.ndarray:
        head, cap = self.head_pa, self.cfg.channel_max_pa
        gauge = np.zeros(N_CHANNELS)
        if self.p0 is not None:
            arm = self.p0 + head
            if np.any(arm > cap):
                k = int(np.argmax(arm))
                self.faults["capped"] = (
                    f"at {self.arm_depth_m:.1f} m chamber channel {self.cfg.arm_channels[k]} needs "
                    f"{arm[k] / 1e3:.1f} kPa: capped at {cap / 1e3:.0f} kPa (the arm relaxes)"
                )
                self._abort("descended too deep for the setpoints: capped at 500 kPa")
                arm = np.minimum(arm, cap)
            else:
                self.faults.pop("capped", None)
            gauge[self._arm] = arm
        if self.gripper_p0 is not None:
            gauge[self.cfg.gripper_channel] = min(self.gripper_p0 + head, cap)
        return self.guard(gauge, head, self.top_head_pa)

    def guard(
        self, gauge: np.ndarray, head_pa: float, top_head_pa: float | None = None
    ) -> np.ndarray:
        """Clip to 0..500 kPa, the arm's chambers to the head at its shallowest end
        (``top_head_pa``, default ``head_pa``) plus their differential limit, the gripper (at
        the tip) to the tip's head plus its limit."""
        top = np.full(N_CHANNELS, self.cfg.channel_max_pa)
        shallow = head_pa if top_head_pa is None else top_head_pa
        top[self._arm] = np.minimum(
            top[self._arm], shallow + np.asarray(self.cfg.differential_max_pa)
        )
        top[self.cfg.gripper_channel] = min(
            self.cfg.channel_max_pa, head_pa + self.cfg.gripper_max_pa
        )
        return np.clip(gauge, 0.0, top)

    def _check_settled(self, now_s: float) -> None:
        m, fresh = self.measured_pa, self.measured_at_s
        tol = self.cfg.settle_tolerance_pa
        if self.mode == "settling" and m is not None and fresh > self._settle_since_s:
            err = float(np.max(np.abs(m[self._arm] - self.gauge_pa[self._arm])))
            if err <= tol:
                self.mode = "at_target"
                self._emit(self.command_id, True, "arrived")
            elif now_s - self._settle_since_s > self.cfg.settle_timeout_s:
                self.mode = "at_target"
                self.faults["settle"] = (
                    f"pressures {err / 1e3:.1f} kPa off their setpoints after "
                    f"{self.cfg.settle_timeout_s:g} s"
                )
                self._emit(self.command_id, True, f"arrived, not settled: {self.faults['settle']}")
        since = self._gripper_settle_since_s
        if since is not None and m is not None and fresh > since:
            ch = self.cfg.gripper_channel
            err = abs(m[ch] - self.gauge_pa[ch])
            if err <= tol or now_s - since > self.cfg.settle_timeout_s:
                self.gripper_mode = "closed" if self.gripper_mode == "closing" else "open"
                self._gripper_settle_since_s = None
                self._emit(self.gripper_command_id, True, f"gripper {self.gripper_mode}")


def _angle(rad: float | None) -> float:
    """A roll or pitch to rotate the mount offset with (0 when not known or not finite)."""
    return float(rad) if rad is not None and np.isfinite(rad) and abs(rad) <= np.pi else 0.0
