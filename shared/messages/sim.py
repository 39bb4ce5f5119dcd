"""Messages of the sim domain (see docs/architecture.md). Export every type in __all__."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message

__all__: list[str] = ["AnimalState", "WorldState"]

# -- the seabed world's dynamic state (sim.world publishes; sim.camera renders it) -------------
AnimalPlace = Literal["seabed", "gripper", "basket"]


class AnimalState(msgspec.Struct, kw_only=True):
    """Where one animal of the seeded world is now (``id`` indexes ``World.animals``).

    On the seabed it lies at ``north_m``/``east_m`` (NED) with its long axis at ``yaw_rad``
    from north; an animal that was moved lies on the sand (no longer buried).
    """

    id: Annotated[int, msgspec.Meta(ge=0)]
    place: AnimalPlace = "seabed"
    north_m: float = 0.0
    east_m: float = 0.0
    yaw_rad: float = 0.0


class WorldState(Message):
    """Every animal's place; ``seed`` names the world (sim/world generates it from the seed)."""

    seed: Annotated[int, msgspec.Meta(ge=0)]
    animals: list[AnimalState] = []
