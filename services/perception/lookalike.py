"""Look-alikes (pure): a blob's shape and texture, and the rule that tells a stone shaped like
an animal, or an empty scallop shell, from the animal it mimics.

What separates them in the top camera (the sim draws them so: sim/camera/species.py):

- an urchin's spines are a purple halo around its dark test, and make its outline ragged; a
  stone the size of one is a smooth dark disc with only sand around it (``halo``: how dark the
  purple pixels of a ring a little outside the blob are, over the blob's own contrast;
  ``roughness``: outline length over its convex hull's);
- an empty shell's two valves lie open side by side: next to the cream outer valve that looks
  like a scallop lies its bare inner valve, brighter than the sand and white to bluish, not
  cream (``valve``: the largest such region touching the blob, in the blob's areas);
- a stone like a sea cucumber is not told apart yet: the sim paints it the sea cucumber's
  colours, and its papillae did not show in any texture measure tried (bright-pixel share,
  fine-scale contrast, rim-over-centre brightness, outline roughness) at 0.33-0.6 m.

All features are vectorised over the blob's box and its surroundings (numpy / OpenCV).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class BlobShape:
    """Shape and texture of one detected blob (dimensionless)."""

    roughness: float  # outline length / its convex hull's (1: convex; spines and warts: more)
    halo: float  # the ring a little outside: darkness where purple, over the body's contrast
    valve: float  # a pale region touching it (an open inner valve), in the blob's areas


@dataclass(frozen=True)
class LookalikeRules:
    """The look-alike rule's thresholds (perception's declared params ``lookalike_*``)."""

    urchin_min_halo: float = 0.08  # an urchin's spines darken the ring around it at least this
    urchin_min_roughness: float = 1.05  # ... or make its outline at least this rough
    shell_min_valve: float = 0.4  # a pale region this big beside a "scallop": an empty shell
    halo_gap: float = 0.1  # the ring starts this far out (of the blob's short side) ...
    halo_band: float = 0.25  # ... and is this wide (past the blurred edge and shadow)
    halo_max_green: float = -6.0  # a spine pixel's (green - red) below the sand's by this
    valve_min_ratio: float = 1.2  # an inner valve is this much brighter than the sand ...
    valve_min_blue: float = 4.0  # ... and bluer: its (blue - red) this far above the sand's


def blob_shape(
    region: np.ndarray,
    contour: np.ndarray,
    maps: tuple[np.ndarray, np.ndarray, np.ndarray],
    box: tuple[int, int, int, int],
    rules: LookalikeRules = LookalikeRules(),
) -> BlobShape:
    """Features of the blob ``region`` (bool, the box's size) at ``box`` (x, y, w, h) of the
    full-image feature maps ``maps``: brightness over the sand's, (green - red) and
    (blue - red) over the sand's; ``contour`` its outline (box coordinates)."""
    ratio, gr, br = maps
    x, y, w, h = box
    roughness = cv2.arcLength(contour, True) / max(
        cv2.arcLength(cv2.convexHull(contour), True), 1.0
    )
    short = max(min(w, h), 1)
    gap = max(int(round(short * rules.halo_gap)), 1)
    band = max(int(round(short * rules.halo_band)), 2)
    pad = max(gap + band, 2 * short) + 1  # the open valve lies one diameter away
    H, W = ratio.shape
    x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + w + pad, W), min(y + h + pad, H)
    inside = np.zeros((y1 - y0, x1 - x0), np.uint8)
    inside[y - y0 : y - y0 + h, x - x0 : x - x0 + w] = region
    lum, green, blue = ratio[y0:y1, x0:x1], gr[y0:y1, x0:x1], br[y0:y1, x0:x1]
    near = _grown(inside, gap)
    ring = (_grown(inside, gap + band) > 0) & (near == 0)
    contrast = max(1.0 - float(np.median(lum[inside > 0])), 0.05)
    halo = 0.0
    if ring.any():  # spines: darker than the sand and purple (green well below red)
        dark = np.clip(1.0 - lum[ring], 0.0, 1.0) * (green[ring] < rules.halo_max_green)
        halo = float(np.mean(dark)) / contrast
    # an open valve: regions brighter and bluer than the sand (white, not cream; its
    # hollow's shading breaks it up: closed first) touching the blob
    pale = ((lum > rules.valve_min_ratio) & (blue > rules.valve_min_blue)).astype(np.uint8)
    pale = cv2.morphologyEx(pale, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) & (inside == 0)
    count, labels = cv2.connectedComponents(pale, connectivity=8)
    touching = np.unique(labels[(_grown(inside, gap + 1) > 0) & (pale > 0)])
    sizes = np.bincount(labels.ravel(), minlength=count)
    valve = float(sizes[touching[touching > 0]].sum()) / max(int(region.sum()), 1)
    return BlobShape(round(float(roughness), 3), round(halo, 3), round(valve, 3))


def _grown(mask: np.ndarray, px: int) -> np.ndarray:
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * px + 1, 2 * px + 1))
    return cv2.dilate(mask, k)


def lookalike(
    species: str, shape: BlobShape, rules: LookalikeRules = LookalikeRules()
) -> str | None:
    """What a blob classified as ``species`` really is when it is a look-alike: "stone" (an
    urchin's size and colour, smooth and without spines) or "shell" (an empty scallop
    shell, its pale inner valve beside it); None: the animal."""
    if (
        species == "urchin"
        and shape.halo < rules.urchin_min_halo
        and shape.roughness < rules.urchin_min_roughness
    ):
        return "stone"
    if species == "scallop" and shape.valve > rules.shell_min_valve:
        return "shell"
    return None
