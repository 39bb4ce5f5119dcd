"""The sequencer's parameters, declared once (unit, default, bounds), and the settings the
mission API reads from them."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from shared.config import ConfigError, Params, param
from shared.frames import DEFAULT_MOUNTS

PARAMS = Params(
    (
        param("mission", str, "missions/collect.py",
              help="the mission file: a Python script (async def mission(rov)) or a TOML plan"),
        param("autostart", bool, True, help="start the mission as soon as the stack is ready"),
        param("ready_timeout_s", float, 60.0, unit="s", min=1.0, max=3600.0,
              help="wall time to wait for the vehicle, manipulator and perception before starting"),
        param("require_manipulator", bool, True, help="do not start without manipulator state"),
        param("require_perception", bool, True, help="do not start before perception reports"),
        param("max_depth_m", float, 40.0, unit="m", min=0.5, max=50.0,
              help="deepest depth a mission may ask for (checked before and during the dive)"),
        param("search_altitude_m", float, 0.6, unit="m", min=0.2, max=5.0,
              help="height above the seabed while searching (downward rangefinder)"),
        param("pick_altitude_m", float, 0.33, unit="m", min=0.2, max=0.6,
              help="height above the seabed while the arm reaches (the vehicle settles there)"),
        param("retries", int, 4, min=0, max=10, help="a failed grasp is retried this many times"),
        param("basket_capacity", int, 8, min=1, max=100, help="animals the basket holds"),
        param("lane_spacing_m", float, 0.0, unit="m", min=0.0, max=20.0,
              help="lawnmower lane spacing (0: the top camera's swath less the overlap)"),
        param("lane_overlap", float, 0.25, min=0.0, max=0.8, help="swath overlap between lanes"),
        param("search_speed_m_s", float, 0.3, unit="m/s", min=0.05, max=2.0,
              help="speed assumed for timed legs (no DVL)"),
        param("search_surge", int, 350, min=50, max=1000,
              help="MANUAL_CONTROL x of a timed leg (no DVL); must give search_speed_m_s"),
        param("camera", str, "top", help="the camera perception looks through"),
        param("min_confidence", float, 0.7, min=0.0, max=1.0,
              help="a target is offered to the mission once perception was this sure of it"),
        param("camera_hfov_deg", float, 90.0, unit="deg", min=10.0, max=170.0,
              help="top camera field of view when no calibration has arrived"),
        param("goto_tolerance_m", float, 0.05, unit="m", min=0.02, max=2.0,
              help="how close the vehicle must get over a target before settling"),
        param("reach_radius_m", float, 0.06, unit="m", min=0.0, max=0.2,
              help="a target farther than this from the arm's axis moves the vehicle first"),
        param("reacquire_radius_m", float, 0.35, unit="m", min=0.05, max=2.0,
              help="a target not seen again within this of where it was is lost"),
        param("verify_radius_m", float, 0.10, unit="m", min=0.01, max=0.5,
              help="after a grasp, an animal of its species still seen this close to the spot (any "
                   "other within half of it): the grasp failed (a failed grasp nudges it)"),
        param("frames_to_confirm", int, 4, min=1, max=20, help="fresh frames looked at to re-find or verify"),
        param("step_timeout_s", float, 600.0, unit="s", min=5.0, max=7200.0,
              help="longest a single step (a search leg, a pick, a dive) may take"),
        param("surface_timeout_s", float, 300.0, unit="s", min=10.0, max=7200.0,
              help="longest the ascent may take"),
        param("ready_settle_s", float, 3.0, unit="s", min=0.0, max=60.0,
              help="the stack must have been ready this long before the mission starts (a "
                   "booting autopilot's failsafe flag can come and go)"),
        param("arm_wait_s", float, 30.0, unit="s", min=0.0, max=600.0,
              help="an arm the autopilot refuses (pre-arm checks: it is still booting) is "
                   "asked again every second for this long"),
        param("surface_at_end", bool, True, help="surface when the mission script returns underwater"),
        param("abort_arm", str, "vent", choices=("vent", "stop"),
              help="on abort/failsafe the arm stops, then vents (vent) or holds (stop)"),
        param("abort_vehicle", str, "surface", choices=("surface", "hold"),
              help="on abort (default) and failsafe the vehicle surfaces or holds its depth"),
        param("basket_m", list, list(DEFAULT_MOUNTS.basket_drop_m), item_type=float,
              help="where the gripper opens over the basket, base_link (m)"),
        param("stow_arm_m", list, [0.0, 0.0, -0.26], item_type=float,
              help="the arm's rest point between picks, arm_mount (m)"),
        param("state_rate_hz", float, 2.0, unit="Hz", min=0.2, max=20.0, help="sequencer/state rate"),
        # -- picking (services/sequencer/pick/): the procedure's limits and timings -----------
        param("max_repositions", int, 2, min=0, max=10,
              help="vehicle moves per pick to bring a target within reach_radius_m"),
        param("max_lost", int, 2, min=1, max=10, help="a target lost this many times is given up"),
        param("max_errors", int, 2, min=1, max=10,
              help="a target whose pick failed this many times (a refused move, a timeout) is given up"),
        param("max_aims", int, 4, min=0, max=20,
              help="reaches abandoned because the target moved under the arm, per pick"),
        param("max_corrections", int, 3, min=0, max=10, help="re-aims of the tip before closing"),
        param("basket_ignore_m", float, 0.14, unit="m", min=0.0, max=1.0,
              help="detections this close to the basket's image on the seabed are its contents"),
        param("arm_travel_speed_m_s", float, 0.08, unit="m/s", min=0.01, max=0.5,
              help="the arm's moves between park, hover and lift"),
        param("arm_reach_speed_m_s", float, 0.08, unit="m/s", min=0.01, max=0.5,
              help="the last few centimetres down onto the animal"),
        param("arm_correct_speed_m_s", float, 0.1, unit="m/s", min=0.01, max=0.5,
              help="a correction of the tip before closing"),
        param("correct_m", float, 0.002, unit="m", min=0.0005, max=0.05,
              help="re-aim before closing if the target moved this much under the gripper"),
        param("arm_settle_s", float, 0.6, unit="s", min=0.0, max=5.0,
              help="the camera's view of the arm lags its moves by this (frames stamped later show it)"),
        param("double_m", float, 0.4, unit="m", min=0.0, max=2.0,
              help="another track this close to a picked animal was likely the same animal"),
        param("max_drift_m", float, 0.12, unit="m", min=0.01, max=1.0,
              help="a target that moved more under the arm while it reached is looked at again"),
        param("frame_timeout_s", float, 6.0, unit="s", min=0.5, max=60.0,
              help="longest wait (service time) for a fresh perception frame"),
        param("fresh_position_s", float, 0.35, unit="s", min=0.05, max=5.0,
              help="the DVL fix an aim is computed from must be this fresh"),
        param("reach_s", float, 1.0, unit="s", min=0.0, max=10.0,
              help="how far ahead the aim of the reach looks (its expected duration)"),
        param("correct_s", float, 0.3, unit="s", min=0.0, max=5.0,
              help="a correction's expected duration to start with (then measured)"),
        param("close_s", float, 0.1, unit="s", min=0.0, max=2.0,
              help="from the close command to the fingers shutting (sim dives: 0.01-0.11 s)"),
        param("settle_tolerance_m", float, 0.03, unit="m", min=0.005, max=0.3,
              help="how close to pick_altitude_m the vehicle settles before the arm reaches"),
        param("settle_timeout_s", float, 60.0, unit="s", min=1.0, max=600.0,
              help="longest the vehicle may take to settle (or land)"),
        param("approach_timeout_s", float, 120.0, unit="s", min=5.0, max=3600.0,
              help="longest a move over a target may take (at most step_timeout_s)"),
        param("nudge_min_m", float, 0.03, unit="m", min=0.0, max=0.5,
              help="without a DVL, offsets smaller than this are not nudged"),
        param("judge_timeout_s", float, 20.0, unit="s", min=1.0, max=120.0,
              help="longest wait for perception's grasp verdict (perception/cmd/judge_grasp)"),
        param("servo", bool, True,
              help="close the final approach on the top camera (perception/servo); false: "
                   "dead reckoning only (re-aims from the DVL)"),
        param("servo_done_m", float, 0.005, unit="m", min=0.001, max=0.05,
              help="visual servoing closes when the target is this close to the tip"),
        param("servo_gain", float, 0.8, min=0.1, max=1.0,
              help="part of the measured offset each servo move corrects"),
        param("servo_max_moves", int, 6, min=1, max=20, help="servo moves before closing anyway"),
        param("servo_max_step_m", float, 0.04, unit="m", min=0.002, max=0.1,
              help="longest single servo move of the arm's goal"),
        param("land_above_current_m_s", float, 0.8, unit="m/s", min=0.0, max=5.0,
              help="land (vehicle/cmd/land) before reaching when the current exceeds this"),
        param("current_m_s", float, 0.0, unit="m/s", min=0.0, max=5.0,
              help="the bottom current the mission is told of (0: unknown; the vehicle's "
                   "report, when it gives one, is used instead)"),
    )
)  # fmt: skip


@dataclass(frozen=True)
class Settings:
    """What the mission API needs of the config; ``defaults()`` gives PARAMS' defaults."""

    max_depth_m: float
    require_manipulator: bool
    require_perception: bool
    search_altitude_m: float
    pick_altitude_m: float
    retries: int
    basket_capacity: int
    lane_spacing_m: float
    lane_overlap: float
    search_speed_m_s: float
    search_surge: int
    camera: str
    min_confidence: float
    camera_hfov_deg: float
    goto_tolerance_m: float
    reach_radius_m: float
    reacquire_radius_m: float
    verify_radius_m: float
    frames_to_confirm: int
    step_timeout_s: float
    surface_timeout_s: float
    ready_settle_s: float
    arm_wait_s: float
    surface_at_end: bool
    abort_arm: str
    abort_vehicle: str
    basket_m: tuple[float, float, float]
    stow_arm_m: tuple[float, float, float]
    # picking (services/sequencer/pick/)
    max_repositions: int
    max_lost: int
    max_errors: int
    max_aims: int
    max_corrections: int
    basket_ignore_m: float
    arm_travel_speed_m_s: float
    arm_reach_speed_m_s: float
    arm_correct_speed_m_s: float
    correct_m: float
    arm_settle_s: float
    double_m: float
    max_drift_m: float
    frame_timeout_s: float
    fresh_position_s: float
    reach_s: float
    correct_s: float
    close_s: float
    settle_tolerance_m: float
    settle_timeout_s: float
    approach_timeout_s: float
    nudge_min_m: float
    judge_timeout_s: float
    land_above_current_m_s: float
    current_m_s: float
    servo: bool = True
    servo_done_m: float = 0.005
    servo_gain: float = 0.8
    servo_max_moves: int = 6
    servo_max_step_m: float = 0.04

    @classmethod
    def from_config(cls, config: Any) -> Settings:
        values = {f.name: config[f.name] for f in fields(cls) if f.name in config}
        for name in ("basket_m", "stow_arm_m"):
            if name in values:
                if len(values[name]) != 3:
                    raise ConfigError(
                        "<sequencer>", name, f"expected [x, y, z] in m, got {values[name]!r}"
                    )
                values[name] = tuple(float(v) for v in values[name])
        return cls(**values)

    @classmethod
    def defaults(cls, **overrides: Any) -> Settings:
        """PARAMS' defaults, with ``overrides`` (checked as config keys) replacing some."""
        return cls.from_config(PARAMS.load(overrides, "<settings>"))
