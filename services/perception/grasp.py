"""The grasp verdict (pure): held, missed or stone, from what the top camera sees.

Two looks, as the sequencer moves the arm (services/perception/judging.py serves them):

- between the gripper's fingers, closed over the basket: the mean grey-level change from the
  closed, empty gripper seen there just before (``view_change``). Measured in sim dives: held
  animals changed it by 8-90 (mostly > 20; a sea cucumber held by one end the least), an empty
  gripper by 1-4, once by 19 (cause not found). What changed, if it is grey and mid-bright (the
  sim's stones; animals are dark, purple or cream), is a stone;
- the spot on the seabed, the gripper opened over the basket: an animal still there in
  ``seen_again`` frames (``there``), none in two at least (``gone``) or ``unclear``.

The view alone decides only when the spot is unclear; an animal still at the spot outweighs it
unless the change is large (a neighbour lies there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GraspRules:
    held_change: float = 10.0  # the view changed this much: something is held (spot unclear)
    empty_change: float = 5.0  # ... at most this: the gripper is empty (spot gone)
    full_change: float = 25.0  # ... at least this: held even with an animal at the spot
    seen_again: int = 2  # frames with an animal at the spot: it is still there
    stone_max_chroma: float = 14.0  # grey levels: a stone's colour channels differ this little
    stone_min_grey: float = 60.0  # ... and it is this bright at least (animals are darker)
    stone_max_grey: float = 160.0  # ... and at most this (a cream scallop is brighter)
    stone_pixel_change: float = 20.0  # pixels that changed this much show what is held


def median_patch(patches: list[list[int]]) -> np.ndarray | None:
    """The median of some frames' gripper patches (BGR, flat), or None."""
    if not patches:
        return None
    shapes = {len(p) for p in patches}
    if len(shapes) != 1:
        return None
    return np.median(np.asarray(patches, float), axis=0)


def view_change(patch: np.ndarray | None, reference: np.ndarray | None) -> float | None:
    """Mean grey-level change between the fingers from the empty gripper (None: unknown)."""
    if patch is None or reference is None or patch.shape != reference.shape:
        return None
    return float(np.abs(patch - reference).mean())


def looks_like_stone(
    patch: np.ndarray | None, reference: np.ndarray | None, rules: GraspRules = GraspRules()
) -> bool:
    """Whether what changed between the fingers is grey and mid-bright (a stone)."""
    if patch is None or reference is None or patch.shape != reference.shape or patch.size % 3:
        return False
    px, ref = patch.reshape(-1, 3), reference.reshape(-1, 3)
    changed = np.abs(px - ref).mean(axis=1) >= rules.stone_pixel_change
    if changed.sum() < max(3, len(px) // 4):
        return False
    bgr = px[changed].mean(axis=0)
    grey = float(bgr.mean())
    chroma = float(bgr.max() - bgr.min())
    return chroma <= rules.stone_max_chroma and rules.stone_min_grey <= grey <= rules.stone_max_grey


def spot_verdict(there: int, empty: int, rules: GraspRules = GraspRules()) -> str:
    """What fresh frames say of the spot after a grasp: ``there`` (an animal showed near it in
    ``seen_again`` frames), ``gone`` (none showed, in two frames at least) or ``unclear``."""
    if there >= rules.seen_again:
        return "there"
    return "gone" if empty >= 2 else "unclear"


def grasp_taken(change: float | None, spot: str, rules: GraspRules = GraspRules()) -> bool:
    """Whether a closed grasp holds the animal, from the view change and the spot's verdict."""
    if spot == "there":  # still lying there: held only if the gripper is clearly full
        return change is not None and change >= rules.full_change
    if spot == "gone":  # gone from the seabed: held unless the gripper looks empty
        return change is None or change > rules.empty_change
    return change is not None and change >= rules.held_change


def confidence(change: float | None, spot: str, taken: bool, rules: GraspRules) -> float:
    """How sure the verdict is (0..1): both looks agreeing is surest."""
    view_says = None if change is None else change >= rules.held_change
    spot_says = {"there": False, "gone": True}.get(spot)
    if view_says is None and spot_says is None:
        return 0.3
    agree = [v == taken for v in (view_says, spot_says) if v is not None]
    return round(0.5 + 0.45 * sum(agree) / 2 - 0.25 * agree.count(False), 2)
