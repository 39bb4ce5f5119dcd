"""The seabed world (pure, seeded): patch, depth, animals, stones, sand, water, current, basket,
and the dynamic state of the animals (seabed / gripper / basket).

    world = generate({"world_seed": 7})          # the same world in every process
    state = DynamicState(world)                  # every animal where it was generated
    state.grasp(state.nearest_on_seabed(n, e, 0.03)); state.drop_in_basket()
    msg = state.to_message(clock.now_ns())       # WorldState for sim/world/state

No I/O and no transport: sim.camera renders it, a sim.world component publishes its state.
See docs/camera.md.
"""

from sim.world.current import CurrentField
from sim.world.generate import generate
from sim.world.model import (
    SPECIES,
    TRAITS,
    Animal,
    Basket,
    Sand,
    Species,
    SpeciesTraits,
    Stone,
    Water,
    World,
)
from sim.world.params import WORLD_PARAMS, world_config
from sim.world.state import DynamicState, WorldStateError

__all__ = [
    "SPECIES",
    "TRAITS",
    "WORLD_PARAMS",
    "Animal",
    "Basket",
    "CurrentField",
    "DynamicState",
    "Sand",
    "Species",
    "SpeciesTraits",
    "Stone",
    "Water",
    "World",
    "WorldStateError",
    "generate",
    "world_config",
]


# -- the sim.world component (sim/world/component.py): the world's dynamics on the bus --------
from shared.config import Params as _Params  # noqa: E402
from shared.config import param as _param  # noqa: E402
from shared.runtime import Component as _Component  # noqa: E402

PARAMS = _Params((
    *WORLD_PARAMS.items,
    _param("rate_hz", float, 2.0, unit="Hz", min=0.2, max=50.0,
           help="sim/world/state rate (also sent at once on every change)"),
    _param("disturb_m", float, 0.03, unit="m", min=0.0, max=0.5,
           help="a failed grasp nudges the animal up to this far along the current"),
))  # fmt: skip
COMPONENT = _Component(
    "sim.world",
    PARAMS,
    "sim.world.component:run",
    "the seabed world's dynamics: grasps, carried animals, the basket",
)
