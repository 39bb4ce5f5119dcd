"""The seabed world's data model: species, animals, stones, look-alikes, sand, water, basket
(pure data).

Positions are NED metres (``ned`` frame, origin at the dive start on the surface); the seabed is
the plane at ``World.depth_m``. Yaw is the angle of an object's long axis from north towards
east. Looks (sprite seeds, tints) are data here; sim/camera turns them into pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from sim.world.current import CurrentField

Species = Literal["sea_cucumber", "urchin", "scallop"]
SPECIES: tuple[Species, ...] = ("sea_cucumber", "urchin", "scallop")


@dataclass(frozen=True)
class SpeciesTraits:
    """Size and stiffness ranges of one species (SI). ``width`` and ``height`` are fractions
    of the length; stiffness is the effective contact modulus the gripper feels."""

    length_m: tuple[float, float]
    width_ratio: tuple[float, float]
    height_ratio: float
    stiffness_pa: tuple[float, float]
    density_kg_m3: float
    max_burial: float  # the largest fraction of the body the sand may cover


TRAITS: dict[Species, SpeciesTraits] = {
    # Apostichopus japonicus: 10-25 cm, soft (~1e6 Pa, Gong et al. 2019), often half in the sand.
    "sea_cucumber": SpeciesTraits((0.10, 0.25), (0.28, 0.40), 0.55, (0.5e6, 2.0e6), 1050.0, 0.5),
    # Strongylocentrotus nudus: test 5-9 cm plus spines; the footprint counts the spines.
    "urchin": SpeciesTraits((0.07, 0.13), (1.0, 1.0), 0.45, (2.0e7, 8.0e7), 1100.0, 0.35),
    # Patinopecten yessoensis: fan-shaped shell 7-14 cm, flat, often dusted with sand.
    "scallop": SpeciesTraits((0.07, 0.14), (0.92, 1.0), 0.22, (0.5e9, 2.0e9), 1300.0, 0.4),
}


@dataclass(frozen=True)
class Animal:
    id: int
    species: Species
    north_m: float
    east_m: float
    yaw_rad: float
    length_m: float
    width_m: float
    height_m: float
    stiffness_pa: float
    mass_kg: float
    burial: float  # fraction of the body under sand, 0..TRAITS.max_burial
    look_seed: int  # the renderer's sprite seed
    tint: float  # colour variation within the species, -1..1


@dataclass(frozen=True)
class Stone:
    id: int
    north_m: float
    east_m: float
    yaw_rad: float
    radius_m: float
    height_m: float
    burial: float
    look_seed: int
    shade: float  # grey level variation, -1..1


LookalikeKind = Literal["urchin_stone", "cucumber_stone", "empty_shell"]
LOOKALIKE_KINDS: tuple[LookalikeKind, ...] = ("urchin_stone", "cucumber_stone", "empty_shell")
LOOKALIKE_MIMICS: dict[LookalikeKind, Species] = {
    "urchin_stone": "urchin",
    "cucumber_stone": "sea_cucumber",
    "empty_shell": "scallop",
}


@dataclass(frozen=True)
class Lookalike:
    """Something on the sand that looks like an animal and is none: a dark rounded stone the
    size of an urchin, an elongated dark stone like a sea cucumber, or an empty scallop shell
    (its two valves lying open). ``event`` names what grasping it reports ("stone" or
    "shell"); ``mimics`` the species it resembles. Sizes, tint and burial follow that
    species' ranges."""

    id: int
    kind: LookalikeKind
    north_m: float
    east_m: float
    yaw_rad: float
    length_m: float
    width_m: float
    height_m: float
    stiffness_pa: float
    burial: float
    look_seed: int
    tint: float  # -1..1

    @property
    def mimics(self) -> Species:
        return LOOKALIKE_MIMICS[self.kind]

    @property
    def event(self) -> str:
        return "shell" if self.kind == "empty_shell" else "stone"


@dataclass(frozen=True)
class Sand:
    """The sand's look: base colour (RGB 0..1), ripples, and the texture seed."""

    colour_rgb: tuple[float, float, float]
    ripple_wavelength_m: float
    ripple_heading_rad: float
    ripple_strength: float  # 0..1
    texture_seed: int


@dataclass(frozen=True)
class Water:
    """Light and turbidity: per-channel attenuation (1/m, RGB), the veiling light colour seen
    through deep water (RGB 0..1), ambient daylight at the seabed and the vehicle lamps."""

    attenuation_rgb_per_m: tuple[float, float, float]
    veil_rgb: tuple[float, float, float]
    ambient: float
    lamp: float  # lamp irradiance at 1 m, relative to a fully lit surface
    snow_per_frame: int  # marine snow particles in view
    turbidity: float = 1.0  # the world's turbidity plus the sand the current holds in suspension


@dataclass(frozen=True)
class Basket:
    """The collecting basket under the vehicle's starboard bow, in base_link (FRD, m).

    ``mouth_m`` is the centre of its open top, ``size_m`` its (length along x, width along y,
    depth down); ``drop_m`` is where the gripper opens to drop an animal (inside the mouth and
    within the arm's workspace).
    """

    mouth_m: tuple[float, float, float] = (0.20, 0.17, 0.34)
    size_m: tuple[float, float, float] = (0.16, 0.10, 0.10)
    drop_m: tuple[float, float, float] = (0.20, 0.16, 0.39)

    def corners_m(self) -> np.ndarray:
        """The 8 corners (8, 3) in base_link: the mouth's 4 (z = mouth), then the bottom's 4."""
        cx, cy, cz = self.mouth_m
        lx, ly, dz = self.size_m
        xs, ys = (cx - lx / 2, cx + lx / 2), (cy - ly / 2, cy + ly / 2)
        ring = [(xs[0], ys[0]), (xs[1], ys[0]), (xs[1], ys[1]), (xs[0], ys[1])]
        return np.array([(x, y, cz) for x, y in ring] + [(x, y, cz + dz) for x, y in ring])


@dataclass(frozen=True)
class World:
    seed: int
    depth_m: float  # seabed depth (the seabed is the plane z = depth_m in NED)
    patch_size_m: float  # animals and stones lie in |north|, |east| <= patch_size_m / 2
    animals: tuple[Animal, ...]
    stones: tuple[Stone, ...]
    sand: Sand
    water: Water
    current: CurrentField
    basket: Basket = field(default_factory=Basket)
    lookalikes: tuple[Lookalike, ...] = ()
    sand_friction: float = 0.5  # sliding friction coefficient on the sand

    def seabed_depth_m(self, north_m: np.ndarray | float, east_m: np.ndarray | float) -> np.ndarray:
        """Depth of the seabed (m) at these NED positions (flat: the same everywhere)."""
        return np.full(np.broadcast(np.asarray(north_m), np.asarray(east_m)).shape, self.depth_m)

    def contains(self, north_m: float, east_m: float) -> bool:
        half = self.patch_size_m / 2
        return abs(north_m) <= half and abs(east_m) <= half

    def animal(self, animal_id: int) -> Animal:
        if not 0 <= animal_id < len(self.animals):
            raise KeyError(
                f"world {self.seed} has no animal {animal_id} (it has {len(self.animals)})"
            )
        return self.animals[animal_id]

    def lookalike(self, lookalike_id: int) -> Lookalike:
        if not 0 <= lookalike_id < len(self.lookalikes):
            raise KeyError(
                f"world {self.seed} has no look-alike {lookalike_id} "
                f"(it has {len(self.lookalikes)})"
            )
        return self.lookalikes[lookalike_id]

    def count(self, species: Species) -> int:
        return sum(a.species == species for a in self.animals)


def ellipsoid_mass_kg(length_m: float, width_m: float, height_m: float, density: float) -> float:
    return density * math.pi / 6.0 * length_m * width_m * height_m
