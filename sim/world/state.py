"""The world's dynamic state: each animal (and look-alike) is on the seabed, held in the gripper
or in the basket.

``DynamicState`` is the pure model the ``sim.world`` component keeps (and publishes as
``WorldState`` on ``sim/world/state``) and the renderer reads. Moves that make no sense (grasp
while holding, drop with an empty gripper, an unknown animal) raise ``WorldStateError`` with
the reason; a received message is checked the same way before it is used.
"""

from __future__ import annotations

import math

import numpy as np

from shared.messages import AnimalState, WorldState
from sim.world.model import World

MOVED_TOLERANCE_M = 1e-3


class WorldStateError(ValueError):
    """A move or a received state that does not fit the world."""


def _generated(objects) -> list[AnimalState]:
    return [AnimalState(id=o.id, north_m=o.north_m, east_m=o.east_m, yaw_rad=o.yaw_rad)
            for o in objects]  # fmt: skip


def _copy(a: AnimalState) -> AnimalState:
    return AnimalState(
        id=a.id, place=a.place, north_m=a.north_m, east_m=a.east_m, yaw_rad=a.yaw_rad
    )


class DynamicState:
    """Animals and look-alikes (``World.lookalikes``: stones like animals, empty shells) each
    lie on the seabed, hang in the gripper or lie in the basket; the gripper holds one thing."""

    def __init__(self, world: World, animals: list[AnimalState] | None = None) -> None:
        self.world = world
        self._animals = _generated(world.animals) if animals is None else animals
        self._lookalikes = _generated(world.lookalikes)

    # -- messages -----------------------------------------------------------------------
    @classmethod
    def from_message(cls, world: World, msg: WorldState) -> DynamicState:
        """Check a received state against the world; animals it leaves out stay as generated."""
        if msg.seed != world.seed:
            raise WorldStateError(
                f"world state is for seed {msg.seed}, this world is seed {world.seed}"
            )
        state = cls(world)
        seen: set[int] = set()
        for a in msg.animals:
            if a.id >= len(world.animals):
                raise WorldStateError(
                    f"world state names animal {a.id}; world {world.seed} has {len(world.animals)}"
                )
            if a.id in seen:
                raise WorldStateError(f"world state lists animal {a.id} twice")
            if not all(math.isfinite(v) for v in (a.north_m, a.east_m, a.yaw_rad)):
                raise WorldStateError(f"animal {a.id} has a non-finite position")
            seen.add(a.id)
            state._animals[a.id] = _copy(a)
        seen.clear()
        for a in msg.lookalikes:
            if a.id >= len(world.lookalikes) or a.id in seen:
                raise WorldStateError(
                    f"world state names look-alike {a.id} twice or beyond the "
                    f"{len(world.lookalikes)} of world {world.seed}"
                )
            if not all(math.isfinite(v) for v in (a.north_m, a.east_m, a.yaw_rad)):
                raise WorldStateError(f"look-alike {a.id} has a non-finite position")
            seen.add(a.id)
            state._lookalikes[a.id] = _copy(a)
        held, fakes = state.held_all(), state.held_lookalikes()
        if len(held) > 1 and not fakes:
            raise WorldStateError(f"world state has {len(held)} animals in the gripper ({held})")
        if len(held) + len(fakes) > 1:
            raise WorldStateError(
                f"world state has {len(held) + len(fakes)} things in the gripper "
                f"(animals {held}, look-alikes {fakes})"
            )
        return state

    def to_message(self, stamp_ns: int = 0) -> WorldState:
        return WorldState(
            stamp_ns=stamp_ns,
            seed=self.world.seed,
            animals=[_copy(a) for a in self._animals],
            lookalikes=[_copy(a) for a in self._lookalikes],
        )

    # -- queries ------------------------------------------------------------------------
    def animal(self, animal_id: int) -> AnimalState:
        self.world.animal(animal_id)  # raises KeyError naming the world
        return self._animals[animal_id]

    def place(self, animal_id: int) -> str:
        return self.animal(animal_id).place

    def held_all(self) -> list[int]:
        return [a.id for a in self._animals if a.place == "gripper"]

    def held(self) -> int | None:
        """The animal in the gripper, or None."""
        held = self.held_all()
        return held[0] if held else None

    def in_basket(self) -> list[int]:
        return [a.id for a in self._animals if a.place == "basket"]

    def on_seabed(self) -> list[int]:
        return [a.id for a in self._animals if a.place == "seabed"]

    def moved(self, animal_id: int) -> bool:
        """True when the animal no longer lies where it was generated (it lies on the sand)."""
        a, g = self.animal(animal_id), self.world.animals[animal_id]
        return (
            a.place != "seabed"
            or math.hypot(a.north_m - g.north_m, a.east_m - g.east_m) > MOVED_TOLERANCE_M
        )

    def seabed_poses(self) -> np.ndarray:
        """(n, 4) rows ``id, north, east, yaw`` of the animals on the seabed."""
        rows = [
            (a.id, a.north_m, a.east_m, a.yaw_rad) for a in self._animals if a.place == "seabed"
        ]
        return np.array(rows, float).reshape(-1, 4)

    def nearest_on_seabed(self, north_m: float, east_m: float, max_distance_m: float) -> int | None:
        """The animal on the seabed whose body is nearest this point, if its centre is within
        ``max_distance_m`` plus half its length (a gripper closing there would catch it)."""
        return _nearest(self._animals, self.world.animals, north_m, east_m, max_distance_m)[0]

    def nearest_thing(
        self, north_m: float, east_m: float, max_distance_m: float
    ) -> tuple[str, int] | None:
        """("animal" | "lookalike", id) of whichever lies nearest this point on the seabed (the
        same reach as ``nearest_on_seabed``), or None."""
        a, da = _nearest(self._animals, self.world.animals, north_m, east_m, max_distance_m)
        k, dk = _nearest(self._lookalikes, self.world.lookalikes, north_m, east_m, max_distance_m)
        if a is None and k is None:
            return None
        return ("animal", a) if a is not None and da <= dk else ("lookalike", k)  # type: ignore[return-value]

    # -- look-alikes ----------------------------------------------------------------------
    def lookalike(self, lookalike_id: int) -> AnimalState:
        self.world.lookalike(lookalike_id)  # raises KeyError naming the world
        return self._lookalikes[lookalike_id]

    def held_lookalikes(self) -> list[int]:
        return [a.id for a in self._lookalikes if a.place == "gripper"]

    def held_lookalike(self) -> int | None:
        held = self.held_lookalikes()
        return held[0] if held else None

    def lookalikes_in_basket(self) -> list[int]:
        """The look-alikes placed in the basket (non-animals: ``stones_placed``)."""
        return [a.id for a in self._lookalikes if a.place == "basket"]

    def lookalike_moved(self, lookalike_id: int) -> bool:
        a, g = self.lookalike(lookalike_id), self.world.lookalikes[lookalike_id]
        return (
            a.place != "seabed"
            or math.hypot(a.north_m - g.north_m, a.east_m - g.east_m) > MOVED_TOLERANCE_M
        )

    def lookalike_poses(self) -> np.ndarray:
        """(n, 4) rows ``id, north, east, yaw`` of the look-alikes on the seabed."""
        rows = [(a.id, a.north_m, a.east_m, a.yaw_rad) for a in self._lookalikes
                if a.place == "seabed"]  # fmt: skip
        return np.array(rows, float).reshape(-1, 4)

    def grasp_lookalike(self, lookalike_id: int) -> None:
        a = self.lookalike(lookalike_id)
        self._require_empty(f"look-alike {lookalike_id}")
        if a.place != "seabed":
            raise WorldStateError(f"cannot grasp look-alike {lookalike_id}: it is in the {a.place}")
        a.place = "gripper"

    def move_lookalike(self, lookalike_id: int, north_m: float, east_m: float) -> None:
        a = self.lookalike(lookalike_id)
        a.north_m, a.east_m = float(north_m), float(east_m)

    # -- moves --------------------------------------------------------------------------
    def _require_empty(self, what: str) -> None:
        held, other = self.held(), self.held_lookalike()
        if held is not None:
            raise WorldStateError(f"cannot grasp {what}: the gripper holds animal {held}")
        if other is not None:
            raise WorldStateError(f"cannot grasp {what}: the gripper holds look-alike {other}")

    def grasp(self, animal_id: int) -> None:
        a = self.animal(animal_id)
        self._require_empty(f"animal {animal_id}")
        if a.place != "seabed":
            raise WorldStateError(f"cannot grasp animal {animal_id}: it is in the {a.place}")
        a.place = "gripper"

    def drop_in_basket(self) -> int:
        """Put the held animal (or look-alike) in the basket; returns its id."""
        held = self._require_held("drop into the basket")
        self._held_list()[held].place = "basket"
        return held

    def release(self, north_m: float, east_m: float, yaw_rad: float | None = None) -> int:
        """Let the held animal (or look-alike) fall on the seabed at this spot; returns its id."""
        held = self._require_held("release")
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            raise WorldStateError("release position must be finite")
        a = self._held_list()[held]
        a.place, a.north_m, a.east_m = "seabed", float(north_m), float(east_m)
        if yaw_rad is not None:
            a.yaw_rad = float(yaw_rad)
        return held

    def _held_list(self) -> list[AnimalState]:
        return self._animals if self.held() is not None else self._lookalikes

    def _require_held(self, what: str) -> int:
        held = self.held()
        if held is None:
            held = self.held_lookalike()
        if held is None:
            raise WorldStateError(f"cannot {what}: the gripper holds nothing")
        return held


def _nearest(states, things, north_m: float, east_m: float, max_distance_m: float):
    """(id, distance) of the thing on the seabed nearest the point within its reach."""
    best, best_d = None, math.inf
    for a in states:
        if a.place != "seabed":
            continue
        d = math.hypot(a.north_m - north_m, a.east_m - east_m)
        if d <= max_distance_m + things[a.id].length_m / 2 and d < best_d:
            best, best_d = a.id, d
    return best, best_d
