"""The world's dynamic state: each animal is on the seabed, held in the gripper or in the basket.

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


class DynamicState:
    def __init__(self, world: World, animals: list[AnimalState] | None = None) -> None:
        self.world = world
        if animals is None:
            animals = [
                AnimalState(id=a.id, north_m=a.north_m, east_m=a.east_m, yaw_rad=a.yaw_rad)
                for a in world.animals
            ]
        self._animals = animals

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
            state._animals[a.id] = AnimalState(
                id=a.id, place=a.place, north_m=a.north_m, east_m=a.east_m, yaw_rad=a.yaw_rad
            )
        held = state.held_all()
        if len(held) > 1:
            raise WorldStateError(f"world state has {len(held)} animals in the gripper ({held})")
        return state

    def to_message(self, stamp_ns: int = 0) -> WorldState:
        return WorldState(
            stamp_ns=stamp_ns,
            seed=self.world.seed,
            animals=[
                AnimalState(
                    id=a.id, place=a.place, north_m=a.north_m, east_m=a.east_m, yaw_rad=a.yaw_rad
                )
                for a in self._animals
            ],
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
        best, best_d = None, math.inf
        for a in self._animals:
            if a.place != "seabed":
                continue
            d = math.hypot(a.north_m - north_m, a.east_m - east_m)
            reach = max_distance_m + self.world.animals[a.id].length_m / 2
            if d <= reach and d < best_d:
                best, best_d = a.id, d
        return best

    # -- moves --------------------------------------------------------------------------
    def grasp(self, animal_id: int) -> None:
        a = self.animal(animal_id)
        held = self.held()
        if held is not None:
            raise WorldStateError(
                f"cannot grasp animal {animal_id}: the gripper holds animal {held}"
            )
        if a.place != "seabed":
            raise WorldStateError(f"cannot grasp animal {animal_id}: it is in the {a.place}")
        a.place = "gripper"

    def drop_in_basket(self) -> int:
        """Put the held animal in the basket; returns its id."""
        held = self._require_held("drop into the basket")
        self._animals[held].place = "basket"
        return held

    def release(self, north_m: float, east_m: float, yaw_rad: float | None = None) -> int:
        """Let the held animal fall on the seabed at this spot; returns its id."""
        held = self._require_held("release")
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            raise WorldStateError("release position must be finite")
        a = self._animals[held]
        a.place, a.north_m, a.east_m = "seabed", float(north_m), float(east_m)
        if yaw_rad is not None:
            a.yaw_rad = float(yaw_rad)
        return held

    def _require_held(self, what: str) -> int:
        held = self.held()
        if held is None:
            raise WorldStateError(f"cannot {what}: the gripper holds nothing")
        return held
