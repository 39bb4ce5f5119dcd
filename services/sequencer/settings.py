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
    surface_at_end: bool
    abort_arm: str
    abort_vehicle: str
    basket_m: tuple[float, float, float]
    stow_arm_m: tuple[float, float, float]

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
