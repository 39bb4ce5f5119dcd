"""Generate the seeded seabed world: the same parameters give the same world in every process.

Each aspect draws from its own random stream (``SeedSequence([seed, stream])``), so adding
stones does not move the animals. Python's ``hash`` is never used (it is salted per process).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sim.world.current import CurrentField
from sim.world.model import (
    LOOKALIKE_KINDS,
    LOOKALIKE_MIMICS,
    SPECIES,
    TRAITS,
    Animal,
    Lookalike,
    Sand,
    Species,
    Stone,
    Water,
    World,
    ellipsoid_mass_kg,
)
from sim.world.params import world_config

_ANIMALS, _STONES, _LOOKS, _ENVIRONMENT, _LOOKALIKES = 1, 2, 3, 4, 5
_PLACE_TRIES = 400
STONE_RADIUS_M = (0.02, 0.20)
PURE_WATER_PER_M = (0.35, 0.06, 0.03)  # absorption of clear sea water (RGB)
TURBID_PER_M = (0.35, 0.30, 0.50)  # added per unit of turbidity (coastal particles)
SNOW_PER_TURBIDITY = 10  # marine snow particles per frame per unit of turbidity
SNOW_PER_SUSPENSION = 40  # sand grains per frame per unit of turbidity from suspended sand
SHELL_HEIGHT_RATIO = 0.35  # an open valve lies flatter than a live scallop


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stream])))


def generate(params: Mapping[str, Any] | None = None, **overrides: Any) -> World:
    """The world for these parameters (see sim/world/params.py; ``overrides`` win)."""
    cfg = world_config({**(params or {}), **{k: v for k, v in overrides.items() if v is not None}})
    seed = cfg.world_seed
    animals = _animals(cfg, _rng(seed, _ANIMALS), _rng(seed, _LOOKS))
    stones = _stones(cfg, animals, _rng(seed, _STONES))
    sand, water, current = _environment(cfg, _rng(seed, _ENVIRONMENT))
    lookalikes = _lookalikes(cfg, animals, _rng(seed, _LOOKALIKES))
    return World(
        seed=seed,
        depth_m=cfg.depth_m,
        patch_size_m=cfg.patch_size_m,
        animals=tuple(animals),
        stones=tuple(stones),
        sand=sand,
        water=water,
        current=current,
        lookalikes=tuple(lookalikes),
        sand_friction=cfg.sand_friction,
    )


def _animals(cfg: Any, rng: np.random.Generator, looks: np.random.Generator) -> list[Animal]:
    counts = {"sea_cucumber": cfg.sea_cucumbers, "urchin": cfg.urchins, "scallop": cfg.scallops}
    species: list[Species] = [s for s in SPECIES for _ in range(counts[s])]
    order = rng.permutation(len(species))
    half = cfg.patch_size_m / 2
    placed: list[tuple[float, float, float]] = []  # north, east, footprint radius
    out: list[Animal] = []
    for i, idx in enumerate(order):
        sp = species[int(idx)]
        t = TRAITS[sp]
        length = float(rng.uniform(*t.length_m))
        width = length * float(rng.uniform(*t.width_ratio))
        radius = length / 2
        near = i < cfg.near_start
        limit = min(cfg.start_radius_m, half) if near else half
        north, east = _place(rng, placed, radius, limit, near)
        placed.append((north, east, radius))
        height = width * t.height_ratio
        lo, hi = t.stiffness_pa
        out.append(
            Animal(
                id=i,
                species=sp,
                north_m=north,
                east_m=east,
                yaw_rad=float(rng.uniform(-math.pi, math.pi)),
                length_m=length,
                width_m=width,
                height_m=height,
                stiffness_pa=float(math.exp(rng.uniform(math.log(lo), math.log(hi)))),
                mass_kg=ellipsoid_mass_kg(length, width, height, t.density_kg_m3),
                burial=float(t.max_burial * cfg.max_burial * rng.beta(1.3, 2.5)),
                look_seed=int(looks.integers(0, 2**31 - 1)),
                tint=float(looks.uniform(-1.0, 1.0)),
            )
        )
    return out


def _place(
    rng: np.random.Generator,
    placed: list[tuple[float, float, float]],
    radius: float,
    limit: float,
    in_disc: bool,
) -> tuple[float, float]:
    """A spot at least a few cm clear of every placed animal; the gap shrinks if crowded."""
    for attempt in range(_PLACE_TRIES):
        if in_disc:
            r, a = limit * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
            north, east = r * math.cos(a), r * math.sin(a)
        else:
            north, east = (float(v) for v in rng.uniform(-limit + radius, limit - radius, 2))
        gap = 0.05 * (1 - attempt / _PLACE_TRIES)
        if all(math.hypot(north - n, east - e) >= radius + r + gap for n, e, r in placed):
            return float(north), float(east)
    return float(north), float(east)  # a crowded patch: let it touch a neighbour


def _lookalikes(cfg: Any, animals: list[Animal], rng: np.random.Generator) -> list[Lookalike]:
    """Stones shaped and coloured like urchins / sea cucumbers, and empty scallop shells, with
    their species' sizes; clear of the animals (and of each other) like the animals are."""
    area = cfg.patch_size_m**2
    stones = int(round(cfg.lookalikes_per_m2 * area))
    shells = int(round(cfg.empty_shells_per_m2 * area))
    kinds = [LOOKALIKE_KINDS[int(rng.integers(0, 2))] for _ in range(stones)]
    kinds += ["empty_shell"] * shells
    half = cfg.patch_size_m / 2
    placed = [(a.north_m, a.east_m, a.length_m / 2) for a in animals]
    out: list[Lookalike] = []
    for kind in kinds:
        t = TRAITS[LOOKALIKE_MIMICS[kind]]
        length = float(rng.uniform(*t.length_m))
        width = length * float(rng.uniform(*t.width_ratio))
        north, east = _place(rng, placed, length / 2, half, False)
        placed.append((north, east, length / 2))
        shell = kind == "empty_shell"
        out.append(
            Lookalike(
                id=len(out),
                kind=kind,
                north_m=north,
                east_m=east,
                yaw_rad=float(rng.uniform(-math.pi, math.pi)),
                length_m=length,
                width_m=width,
                height_m=width * (SHELL_HEIGHT_RATIO * t.height_ratio if shell else t.height_ratio),
                stiffness_pa=float(rng.uniform(1e9, 3e10)),  # shell or rock: rigid
                burial=float(t.max_burial * cfg.max_burial * rng.beta(1.3, 2.5)),
                look_seed=int(rng.integers(0, 2**31 - 1)),
                tint=float(rng.uniform(-1.0, 1.0)),
            )
        )
    return out


def suspended_turbidity(current_mps: float, onset_mps: float, per_mps: float) -> float:
    """Turbidity added by sand the current lifts into suspension: none below the onset speed,
    then growing linearly with the mean current above it."""
    return per_mps * max(current_mps - onset_mps, 0.0)


def _stones(cfg: Any, animals: list[Animal], rng: np.random.Generator) -> list[Stone]:
    half = cfg.patch_size_m / 2
    count = int(round(cfg.stones_per_m2 * cfg.patch_size_m**2))
    an = np.array([(a.north_m, a.east_m, a.length_m / 2) for a in animals]).reshape(-1, 3)
    lo, hi = STONE_RADIUS_M
    out: list[Stone] = []
    for _ in range(count):
        # Many pebbles, few boulders: radius ~ 1/r^2 between lo and hi (inverse transform).
        u = rng.uniform()
        radius = float(1.0 / (1.0 / lo - u * (1.0 / lo - 1.0 / hi)))
        north, east = (float(v) for v in rng.uniform(-half, half, 2))
        yaw, squash = float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0.35, 0.7))
        burial, seed, shade = (
            float(rng.beta(1.5, 3.0) * 0.6),
            int(rng.integers(0, 2**31 - 1)),
            float(rng.uniform(-1, 1)),
        )
        if len(an) and np.any(
            np.hypot(an[:, 0] - north, an[:, 1] - east) < an[:, 2] + radius + 0.02
        ):
            continue  # never on top of an animal (draws stay the same either way)
        out.append(
            Stone(
                id=len(out),
                north_m=north,
                east_m=east,
                yaw_rad=yaw,
                radius_m=radius,
                height_m=radius * squash,
                burial=burial,
                look_seed=seed,
                shade=shade,
            )
        )
    return out


def _environment(cfg: Any, rng: np.random.Generator) -> tuple[Sand, Water, CurrentField]:
    base = np.array([0.64, 0.60, 0.50]) * rng.uniform(0.9, 1.08) + rng.uniform(-0.03, 0.03, 3)
    sand = Sand(
        colour_rgb=tuple(float(v) for v in np.clip(base, 0.2, 0.9)),
        ripple_wavelength_m=float(rng.uniform(0.06, 0.12)),
        ripple_heading_rad=cfg.current_heading_deg * math.pi / 180.0,
        ripple_strength=float(rng.uniform(0.3, 0.7)),
        texture_seed=int(rng.integers(0, 2**31 - 1)),
    )
    suspended = suspended_turbidity(
        cfg.current_mps, cfg.suspension_onset_mps, cfg.suspension_per_mps
    )
    turb = cfg.turbidity + suspended
    att = tuple(p + turb * t for p, t in zip(PURE_WATER_PER_M, TURBID_PER_M, strict=True))
    ambient = 0.9 * math.exp(-0.08 * cfg.depth_m)  # daylight fades with depth
    veil = (0.10 + 0.02 * turb, 0.31, 0.27 - 0.02 * min(turb, 3.0))
    water = Water(
        attenuation_rgb_per_m=att,
        veil_rgb=tuple(v * (0.4 + ambient) for v in veil),
        ambient=ambient,
        lamp=1.0,
        snow_per_frame=int(
            round(SNOW_PER_TURBIDITY * cfg.turbidity + SNOW_PER_SUSPENSION * suspended)
        ),
        turbidity=turb,
    )
    current = CurrentField(
        mean_mps=cfg.current_mps,
        heading_rad=cfg.current_heading_deg * math.pi / 180.0,
        gust_fraction=cfg.gust_fraction,
        phase_rad=float(rng.uniform(0, 2 * math.pi)),
        swing_phase_rad=float(rng.uniform(0, 2 * math.pi)),
    )
    return sand, water, current
