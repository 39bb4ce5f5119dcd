"""The world's parameters, declared once: every component that builds the world (sim.camera,
sim.world, ...) adds ``WORLD_PARAMS`` to its own and gets the same world for the same values."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from shared.config import Config, Params, param

WORLD_PARAMS = Params(
    (
        param(
            "world_seed",
            int,
            1,
            min=0,
            max=2**63 - 1,
            help="seed of the seabed world (same seed, same world)",
        ),
        param(
            "patch_size_m",
            float,
            16.0,
            unit="m",
            min=2.0,
            max=200.0,
            help="side of the square patch holding animals and stones, centred on the dive start",
        ),
        param(
            "depth_m",
            float,
            10.0,
            unit="m",
            min=1.0,
            max=100.0,
            help="seabed depth (the paper's field test: 10 m)",
        ),
        param("sea_cucumbers", int, 20, min=0, max=1000, help="sea cucumbers in the patch"),
        param("urchins", int, 14, min=0, max=1000, help="sea urchins in the patch"),
        param("scallops", int, 14, min=0, max=1000, help="scallops in the patch"),
        param(
            "near_start",
            int,
            3,
            min=0,
            max=50,
            help="of those, animals placed within start_radius_m of the dive start",
        ),
        param(
            "start_radius_m",
            float,
            1.5,
            unit="m",
            min=0.2,
            max=20.0,
            help="radius around the dive start for near_start animals",
        ),
        param("stones_per_m2", float, 1.0, unit="1/m2", min=0.0, max=20.0, help="stone density"),
        param(
            "lookalikes_per_m2",
            float,
            0.0,
            unit="1/m2",
            min=0.0,
            max=5.0,
            help="stones the size and colour of an urchin or a sea cucumber (perception must "
            "reject them)",
        ),
        param(
            "empty_shells_per_m2",
            float,
            0.0,
            unit="1/m2",
            min=0.0,
            max=5.0,
            help="empty scallop shells (open valves, no animal) on the sand",
        ),
        param(
            "sand_friction",
            float,
            0.5,
            min=0.05,
            max=1.5,
            help="sliding friction coefficient of a hull or an object on the sand",
        ),
        param(
            "max_burial",
            float,
            1.0,
            min=0.0,
            max=1.0,
            help="scales each species' largest buried fraction (0: nothing buried)",
        ),
        param(
            "turbidity",
            float,
            1.0,
            min=0.0,
            max=5.0,
            help="scales the water's attenuation (1: coastal water, a few metres of visibility)",
        ),
        param(
            "suspension_onset_mps",
            float,
            0.5,
            unit="m/s",
            min=0.0,
            max=3.0,
            help="current above which the sand goes into suspension (turbidity grows)",
        ),
        param(
            "suspension_per_mps",
            float,
            1.2,
            unit="s/m",
            min=0.0,
            max=10.0,
            help="turbidity added per m/s of mean current above suspension_onset_mps",
        ),
        param(
            "current_mps",
            float,
            0.3,
            unit="m/s",
            min=0.0,
            max=3.0,
            help="mean current 1 m above the seabed (the paper saw ~2 m/s)",
        ),
        param(
            "current_heading_deg",
            float,
            60.0,
            unit="deg",
            min=0.0,
            max=360.0,
            help="direction the current flows towards, from north",
        ),
        param(
            "gust_fraction",
            float,
            0.25,
            min=0.0,
            max=0.6,
            help="the current's speed swings by +- this fraction (travelling gusts)",
        ),
    )
)


def world_config(values: Mapping[str, Any] | None = None, source: str = "<world>") -> Config:
    """The world keys of ``values`` (a component's config, CLI options...), checked against
    WORLD_PARAMS, with defaults for the rest. Other keys are ignored."""
    values = values or {}
    return WORLD_PARAMS.load({k: values[k] for k in WORLD_PARAMS.by_name if k in values}, source)
