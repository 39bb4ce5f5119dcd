"""The seeded world: same seed, same world (in any process); sensible placement and sizes."""

from __future__ import annotations

import math
import subprocess
import sys
from itertools import combinations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.config import ConfigError
from sim.world import SPECIES, TRAITS, generate, world_config
from tests.conftest import REPO

FINGERPRINT = (
    "from sim.world import generate; w = generate({'world_seed': %d});"
    "print(repr((w.animals, w.stones[:20], w.sand, w.water, w.current)))"
)


def test_the_same_seed_gives_the_same_world_in_another_process():
    here = generate({"world_seed": 11})
    out = subprocess.run(
        [sys.executable, "-c", FINGERPRINT % 11],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
        env={"PYTHONHASHSEED": "123", "PATH": ""},
    ).stdout.strip()
    assert out == repr((here.animals, here.stones[:20], here.sand, here.water, here.current))


def test_other_seeds_give_other_worlds():
    a, b = generate({"world_seed": 1}), generate({"world_seed": 2})
    assert a.animals != b.animals and a.stones != b.stones and a.sand != b.sand


def test_counts_follow_the_parameters():
    w = generate({"world_seed": 3, "sea_cucumbers": 5, "urchins": 7, "scallops": 2})
    assert [w.count(s) for s in SPECIES] == [5, 7, 2]
    assert [a.id for a in w.animals] == list(range(14))


def test_more_stones_do_not_move_the_animals():
    a = generate({"world_seed": 4, "stones_per_m2": 0.2})
    b = generate({"world_seed": 4, "stones_per_m2": 3.0})
    assert a.animals == b.animals and len(b.stones) > 5 * len(a.stones)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**40), size=st.floats(4.0, 30.0), near=st.integers(0, 5))
def test_any_world_is_well_formed(seed, size, near):
    w = generate(
        {"world_seed": seed, "patch_size_m": size, "near_start": near, "stones_per_m2": 0.3}
    )
    half = size / 2
    for a in w.animals:
        t = TRAITS[a.species]
        assert abs(a.north_m) <= half and abs(a.east_m) <= half
        assert t.length_m[0] <= a.length_m <= t.length_m[1]
        assert t.stiffness_pa[0] <= a.stiffness_pa <= t.stiffness_pa[1]
        assert 0 <= a.burial <= t.max_burial and a.mass_kg > 0 and a.height_m > 0
        assert -math.pi <= a.yaw_rad <= math.pi
    for a in w.animals[:near]:
        assert math.hypot(a.north_m, a.east_m) <= 1.5 + 1e-9
    for s in w.stones:
        for a in w.animals:
            assert (
                math.hypot(s.north_m - a.north_m, s.east_m - a.east_m)
                >= s.radius_m + a.length_m / 2
            )


def test_animals_do_not_overlap_in_a_roomy_patch():
    w = generate({"world_seed": 5})
    for a, b in combinations(w.animals, 2):
        gap = math.hypot(a.north_m - b.north_m, a.east_m - b.east_m) - (a.length_m + b.length_m) / 2
        assert gap > 0, f"animals {a.id} and {b.id} overlap"


def test_looks_differ_between_species_and_individuals():
    w = generate({"world_seed": 6})
    cucumbers = [a for a in w.animals if a.species == "sea_cucumber"]
    assert len({a.look_seed for a in w.animals}) == len(w.animals)
    assert max(a.width_m / a.length_m for a in cucumbers) < 0.45  # elongated
    assert all(a.width_m == a.length_m for a in w.animals if a.species == "urchin")  # round


def test_seabed_and_current():
    w = generate({"world_seed": 7, "depth_m": 12.0, "current_mps": 0.5})
    assert float(w.seabed_depth_m(1.0, 2.0)) == 12.0
    assert w.seabed_depth_m([0.0, 1.0], [0.0, 1.0]).shape == (2,)
    v = w.current.velocity_ned_mps(0.0, 0.0, 11.0, 0.0, 12.0)  # 1 m above the seabed
    assert 0.5 * 0.7 <= math.hypot(v[0], v[1]) <= 0.5 * 1.3 and v[2] == 0.0
    assert not w.current.velocity_ned_mps(0.0, 0.0, 12.5, 0.0, 12.0).any()  # under the sand


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("world_seed", -1, "below the minimum"),
        ("turbidity", 9.0, "above the maximum"),
        ("depth_m", "deep", "expected a number"),
    ],
)
def test_bad_world_parameters_are_refused_by_name(key, value, words):
    with pytest.raises(ConfigError) as err:
        world_config({key: value})
    assert key in str(err.value) and words in str(err.value)


def test_generate_ignores_other_keys_of_a_component_section():
    assert generate({"world_seed": 8, "name": "top", "fps": 5.0}) == generate({"world_seed": 8})
