"""The world's dynamics (pure, deterministic for a seed): grasps, carried animals, the basket.

Fed the vehicle's true pose (``sim/vehicle/truth``) and the arm's true tip and gripper closure
(``sim/arm/truth``), it decides what the gripper does to the animals:

- *closing* (closure rises past ``CLOSED``): the animal nearest the gripper's axis is grasped
  or not, by the contact model (sim/arm/contact.py) from the position error at closing, the
  animal's size (its width, across which the fingers close), stiffness and burial, and the
  water's speed past the arm (the current at the tip less the vehicle's velocity: it bends
  and swings the soft arm). The position error is the gripper axis' horizontal offset from
  the animal's centre, plus how far the palm (the tip) is outside the band from
  ``PALM_ABOVE_M`` above the animal's visible top to ``PALM_INTO_M`` into it; a buried animal
  moves that band down by ``burial_reach_m`` (the fingers must dig under it) and needs more
  closure. A failed grasp nudges the animal up to ``disturb_m`` along the current (it lies on
  the sand afterwards);
- closing on a *look-alike* (a stone shaped like an animal, an empty shell: World.lookalikes)
  reports a ``stone`` / ``shell`` event; the same contact model decides whether it comes up,
  and one dropped into the basket counts there as a non-animal;
- *held*: the animal moves with the gripper;
- *opening* (closure falls below ``OPEN``): over the basket's mouth it drops in; elsewhere it
  falls to the seabed under the gripper.

The draws use a generator seeded from the world seed, so the same world, poses and closures give
the same outcomes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.frames import DEFAULT_MOUNTS, arm_to_body, body_to_ned
from shared.messages import ArmTruth, SimVehicleTruth, SimWorldEvent
from sim.arm.contact import CLOSED, burial_reach_m, grasp
from sim.world.model import World
from sim.world.state import DynamicState

OPEN = 0.5  # closure below which the gripper has let go
PALM_ABOVE_M = 0.03  # the fingers (6 cm) still close around the body from this high
PALM_INTO_M = 0.02  # the soft palm may press this far into the animal
BASKET_MARGIN_M = 0.03
BASKET_ABOVE_M = 0.08  # the tip may be this far above the mouth (the gripper hangs below it)
GRASP_STREAM = 77
SOFT_PA, RIGID_PA = 1e6, 1e9  # stiffness 0 .. 1 on a log scale between these


def stiffness_fraction(stiffness_pa: float) -> float:
    """The contact model's 0 (soft: a sea cucumber) .. 1 (rigid: a shell) for a modulus."""
    x = (math.log10(max(stiffness_pa, 1.0)) - math.log10(SOFT_PA)) / math.log10(RIGID_PA / SOFT_PA)
    return float(min(max(x, 0.0), 1.0))


@dataclass(frozen=True)
class Pose:
    north_m: float
    east_m: float
    depth_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    velocity_ned_m_s: tuple[float, float, float]
    stamp_s: float


class WorldDynamics:
    def __init__(
        self,
        world: World,
        disturb_m: float = 0.03,
        mount_m: tuple[float, float, float] = DEFAULT_MOUNTS.arm_mount_m,
    ) -> None:
        self.world = world
        self.state = DynamicState(world)
        self.disturb_m = disturb_m
        self.mount_m = mount_m
        self.rng = np.random.Generator(
            np.random.PCG64(np.random.SeedSequence([world.seed, GRASP_STREAM]))
        )
        self.pose: Pose | None = None
        self.closed = False
        self.tip_ned: np.ndarray | None = None
        self.changed = True  # the state differs from the last published one

    # -- inputs ----------------------------------------------------------------------------
    def on_vehicle(self, truth: SimVehicleTruth) -> None:
        p = truth.position_ned_m
        self.pose = Pose(
            p[0],
            p[1],
            p[2],
            truth.roll_rad,
            truth.pitch_rad,
            truth.yaw_rad,
            tuple(truth.velocity_ned_m_s),
            truth.stamp_ns / 1e9,
        )

    def tip_ned_at(self, tip_arm_m: np.ndarray, t_s: float) -> np.ndarray | None:
        """The tip in NED at time ``t_s`` (the pose extrapolated with its velocity)."""
        pose = self.pose
        if pose is None:
            return None
        dt = min(max(t_s - pose.stamp_s, 0.0), 0.5)
        position = (
            np.array([pose.north_m, pose.east_m, pose.depth_m])
            + np.asarray(pose.velocity_ned_m_s) * dt
        )
        body = arm_to_body(np.asarray(tip_arm_m, float), self.mount_m)
        return body_to_ned(body, position, pose.roll_rad, pose.pitch_rad, pose.yaw_rad)

    def on_arm(self, truth: ArmTruth) -> list[SimWorldEvent]:
        """Follow the gripper; returns what happened (grasp, basket, release)."""
        if len(truth.tip_m) != 3 or self.pose is None:
            return []
        t_s = truth.stamp_ns / 1e9
        tip = self.tip_ned_at(np.asarray(truth.tip_m, float), t_s)
        if tip is None or not np.isfinite(tip).all():
            return []
        self.tip_ned = tip
        events: list[SimWorldEvent] = []
        closure = float(truth.gripper_closure)
        if not self.closed and closure >= CLOSED:
            self.closed = True
            if not self.over_basket(
                np.asarray(truth.tip_m, float)
            ):  # closing over the basket grasps nothing
                events.append(self._close(tip, closure, t_s, truth.stamp_ns))
        elif self.closed and closure < OPEN:
            self.closed = False
            event = self._open(tip, np.asarray(truth.tip_m, float), truth.stamp_ns)
            if event is not None:
                events.append(event)
        held, fake = self.state.held(), self.state.held_lookalike()
        if held is not None or fake is not None:
            a = self.state.animal(held) if held is not None else self.state.lookalike(fake)
            if math.hypot(a.north_m - tip[0], a.east_m - tip[1]) > 1e-3:
                a.north_m, a.east_m = float(tip[0]), float(tip[1])
                self.changed = True
        return events

    # -- the gripper closes and opens ------------------------------------------------------
    def _close(self, tip: np.ndarray, closure: float, t_s: float, stamp_ns: int) -> SimWorldEvent:
        if self.state.held() is not None:
            return SimWorldEvent(
                stamp_ns=stamp_ns, kind="grasp", reason="the gripper already holds an animal"
            )
        if self.state.held_lookalike() is not None:
            return SimWorldEvent(
                stamp_ns=stamp_ns, kind="grasp", reason="the gripper already holds a look-alike"
            )
        found = self.state.nearest_thing(float(tip[0]), float(tip[1]), 0.02)
        if found is None:
            return SimWorldEvent(
                stamp_ns=stamp_ns,
                kind="grasp",
                north_m=float(tip[0]),
                east_m=float(tip[1]),
                reason="nothing under the gripper",
            )
        what, ident = found
        fake = what == "lookalike"
        a = self.world.lookalikes[ident] if fake else self.world.animals[ident]
        s = self.state.lookalike(ident) if fake else self.state.animal(ident)
        moved = self.state.lookalike_moved(ident) if fake else self.state.moved(ident)
        at_north, at_east = s.north_m, s.east_m  # where it lay when the gripper closed
        burial = 0.0 if moved else a.burial
        seabed = float(self.world.seabed_depth_m(s.north_m, s.east_m))
        top = seabed - a.height_m * (1.0 - burial)  # depth of the visible top
        palm = float(tip[2]) - burial_reach_m(burial, a.height_m)  # as if over an unburied one
        vertical = max(0.0, (top - PALM_ABOVE_M) - palm, palm - (top + PALM_INTO_M))
        horizontal = math.hypot(float(tip[0]) - s.north_m, float(tip[1]) - s.east_m)
        error = math.hypot(horizontal, vertical)
        flow = self.world.current.velocity_ned_mps(s.north_m, s.east_m, top, t_s, seabed)
        current = self.flow_past_arm(tip, t_s)
        outcome = grasp(
            error,
            a.width_m,
            stiffness_fraction(a.stiffness_pa),
            current,
            closure,
            self.rng,
            burial=burial,
            gust_fraction=self.world.current.gust_fraction,
        )
        if outcome.success:
            (self.state.grasp_lookalike if fake else self.state.grasp)(ident)
        elif self.disturb_m > 0:
            self._nudge(found, flow)
        self.changed = True
        return SimWorldEvent(
            stamp_ns=stamp_ns,
            kind=a.event if fake else "grasp",  # type: ignore[union-attr]
            animal_id=-1 if fake else ident,
            lookalike_id=ident if fake else -1,
            species=a.mimics if fake else a.species,  # type: ignore[union-attr]
            success=outcome.success,
            probability=round(outcome.probability, 4),
            position_error_m=round(error, 5),
            horizontal_error_m=round(horizontal, 5),
            vertical_error_m=round(vertical, 5),
            current_m_s=round(current, 4),
            reason=outcome.reason,
            north_m=at_north,
            east_m=at_east,
        )

    def flow_past_arm(self, tip_ned: np.ndarray, t_s: float) -> float:
        """Horizontal speed (m/s) of the water past the arm: the current at the tip less the
        vehicle's own velocity (a vehicle drifting with the flow feels less of it)."""
        n, e, d = (float(v) for v in tip_ned)
        seabed = float(self.world.seabed_depth_m(n, e))
        flow = self.world.current.velocity_ned_mps(n, e, min(d, seabed - 0.02), t_s, seabed)
        vel = self.pose.velocity_ned_m_s if self.pose is not None else (0.0, 0.0, 0.0)
        return math.hypot(float(flow[0]) - vel[0], float(flow[1]) - vel[1])

    def _nudge(self, found: tuple[str, int], flow: np.ndarray) -> None:
        what, ident = found
        s = self.state.lookalike(ident) if what == "lookalike" else self.state.animal(ident)
        speed = math.hypot(float(flow[0]), float(flow[1]))
        heading = (
            math.atan2(float(flow[1]), float(flow[0]))
            if speed > 1e-6
            else self.rng.uniform(-math.pi, math.pi)
        )
        heading += self.rng.normal(0.0, 0.5)
        d = self.disturb_m * float(self.rng.uniform(0.2, 1.0))
        n, e = s.north_m + d * math.cos(heading), s.east_m + d * math.sin(heading)
        if what == "lookalike":
            self.state.move_lookalike(ident, n, e)
        else:
            self.move(ident, n, e)

    def _open(self, tip: np.ndarray, tip_arm: np.ndarray, stamp_ns: int) -> SimWorldEvent | None:
        held, fake = self.state.held(), self.state.held_lookalike()
        if held is None and fake is None:
            return None
        if held is not None:
            ids, species = {"animal_id": held}, self.world.animals[held].species
        else:
            ids, species = {"lookalike_id": fake}, self.world.lookalikes[fake].mimics
        self.changed = True
        if self.over_basket(tip_arm):
            self.state.drop_in_basket()
            return SimWorldEvent(
                stamp_ns=stamp_ns,
                kind="basket",
                species=species,
                success=True,
                north_m=float(tip[0]),
                east_m=float(tip[1]),
                reason="" if held is not None else "a look-alike, not an animal, in the basket",
                **ids,
            )
        self.state.release(float(tip[0]), float(tip[1]))
        return SimWorldEvent(
            stamp_ns=stamp_ns,
            kind="release",
            species=species,
            north_m=float(tip[0]),
            east_m=float(tip[1]),
            reason="let go away from the basket: it fell on the seabed",
            **ids,
        )

    def over_basket(self, tip_arm_m: np.ndarray) -> bool:
        """True when the gripper hangs in the basket's mouth (base_link box test)."""
        b = self.world.basket
        x, y, z = arm_to_body(np.asarray(tip_arm_m, float), self.mount_m)
        (cx, cy, cz), (lx, ly, dz) = b.mouth_m, b.size_m
        return (
            abs(x - cx) <= lx / 2 + BASKET_MARGIN_M
            and abs(y - cy) <= ly / 2 + BASKET_MARGIN_M
            and cz - BASKET_ABOVE_M <= z <= cz + dz
        )

    # -- tests' hand -----------------------------------------------------------------------
    def move(self, animal_id: int, north_m: float, east_m: float) -> None:
        """Put an animal on the seabed somewhere else (it lies on the sand there)."""
        a = self.state.animal(animal_id)
        if a.place != "seabed":
            raise ValueError(f"animal {animal_id} is in the {a.place}, not on the seabed")
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            raise ValueError("position must be finite")
        a.north_m, a.east_m = float(north_m), float(east_m)
        self.changed = True
