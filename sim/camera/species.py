"""What each species (and a stone) looks like from above, painted on a sprite Canvas.

- sea cucumber: elongated, bowed, dark brown to black, rows of conical warts (papillae) that
  also break its outline;
- urchin: round, a dark purple test under a halo of radiating spines;
- scallop: fan-shaped, light cream to pink-orange, radial ribs from the hinge, growth rings and
  two "ears" at the hinge;
- stone: an irregular grey boulder or pebble, speckled;
- look-alikes (sim/world's ``Lookalike``): a round dark purple-grey stone the size of an
  urchin (no spines: a smooth, speckled outline), an elongated dark brown stone like a sea
  cucumber (no papillae), and an empty scallop shell: its two valves lying open at the hinge,
  showing their pale, bare insides.
Sizes come from the world (sim/world); variation (tint, bow, spine count, ribs) from the
object's seed.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

from sim.camera.sprites import Canvas, Sprite, finish
from sim.world import Animal, Stone
from sim.world.model import Lookalike

ANIMAL_M_PER_PX = 0.001
STONE_M_PER_PX = 0.0015


def _lerp(a, b, t: float) -> np.ndarray:
    return np.asarray(a, np.float32) * (1 - t) + np.asarray(b, np.float32) * t


def _smooth_edge(signed: np.ndarray, width: float) -> np.ndarray:
    """Coverage 0..1 from a signed inside-distance (m), antialiased over ``width`` (m)."""
    return np.clip(signed / width + 0.5, 0.0, 1.0).astype(np.float32)


def _cone(c: Canvas, field: np.ndarray, x_m: float, y_m: float, r_m: float) -> None:
    """Raise a cone (0 at radius ``r_m``, 1 at the centre) into ``field`` (max-combined)."""
    cx, cy = c.to_px(x_m, y_m)
    rp = r_m / c.m_per_px
    h, w = c.shape
    x0, x1 = max(int(cx - rp) - 1, 0), min(int(cx + rp) + 2, w)
    y0, y1 = max(int(cy - rp) - 1, 0), min(int(cy + rp) + 2, h)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    cone = np.clip(1.0 - np.hypot(xx - cx, yy - cy) / max(rp, 0.5), 0.0, 1.0) ** 1.3
    np.maximum(field[y0:y1, x0:x1], cone, out=field[y0:y1, x0:x1])


def paint_sea_cucumber(a: Animal, buried: bool = True) -> Sprite:
    half_l, half_w = a.length_m / 2, a.width_m / 2
    c = Canvas.make(half_l * 1.05, half_w * 1.5, 0.01, ANIMAL_M_PER_PX, a.look_seed)
    rng = c.rng
    bow = float(rng.uniform(-0.6, 0.6)) * half_w
    u = c.x / half_l
    yc = bow * (1 - u**2)
    profile = np.sqrt(np.clip(1 - np.abs(u) ** 2.6, 0, 1)) * (0.93 + 0.07 * u)
    half = half_w * profile
    across = (c.y - yc) / np.maximum(half, 1e-6)
    inside = np.clip(1 - across**2, 0, 1)
    c.height[:] = a.height_m * np.sqrt(inside)
    c.body[:] = _smooth_edge((half - np.abs(c.y - yc)), 1.5 * c.m_per_px) * (profile > 0)
    # papillae: conical warts in dorsal rows, and lateral ones that break the outline
    warts = np.zeros(c.shape, np.float32)
    lateral = np.zeros(c.shape, np.float32)
    n = max(int(a.length_m / (a.width_m * 0.28)), 6)
    for row, size in (
        (-0.55, 0.13),
        (0.55, 0.13),
        (-0.2, 0.1),
        (0.2, 0.1),
        (-1.0, 0.17),
        (1.0, 0.17),
    ):
        for k in range(n):
            xu = -0.92 + 1.84 * (k + float(rng.uniform(0.1, 0.9))) / n
            hp = math.sqrt(max(1 - abs(xu) ** 2.6, 0.0)) * (0.93 + 0.07 * xu)
            if hp < 0.3:
                continue
            yw = bow * (1 - xu**2) + row * half_w * hp * float(rng.uniform(0.92, 1.05))
            r = size * a.width_m * float(rng.uniform(0.7, 1.15)) * (0.6 + 0.4 * hp)
            _cone(c, lateral if abs(row) == 1.0 else warts, xu * half_l, yw, r)
    c.height += (warts * 0.3 + lateral * 0.15) * a.height_m
    c.body[:] = np.maximum(c.body, np.clip(lateral * 3.0, 0, 1))
    t = 0.5 + 0.5 * a.tint
    base = _lerp((0.10, 0.10, 0.08), (0.25, 0.19, 0.12), t)
    blotch = 1.0 + 0.25 * c.noise(0.02) + 0.12 * c.noise(0.004)
    bumps = np.maximum(warts, lateral)
    c.rgb[:] = base * (blotch * (0.75 + 0.9 * bumps**2))[..., None]  # dark bases, pale tips
    c.rgb *= (0.8 + 0.2 * np.abs(across).clip(0, 1))[..., None]  # darker dorsal ridge
    return finish(c, a.burial if buried else 0.0)


def paint_urchin(a: Animal, buried: bool = True) -> Sprite:
    radius = a.length_m / 2
    c = Canvas.make(radius, radius, 0.01, ANIMAL_M_PER_PX, a.look_seed)
    rng = c.rng
    test = radius * float(rng.uniform(0.48, 0.58))
    r = np.hypot(c.x, c.y)
    theta = np.arctan2(c.y, c.x)
    edge = test * (1 + 0.04 * np.cos(5 * theta + float(rng.uniform(0, 2 * np.pi))))
    c.height[:] = a.height_m * np.sqrt(np.clip(1 - (r / edge) ** 2, 0, 1))
    test_cov = _smooth_edge(edge - r, 1.5 * c.m_per_px)
    t = 0.5 + 0.5 * a.tint
    test_rgb = _lerp((0.13, 0.05, 0.15), (0.22, 0.08, 0.22), t)
    ambulacra = 0.85 + 0.15 * np.cos(5 * theta)
    c.rgb[:] = test_rgb * (ambulacra * (1.0 + 0.15 * c.noise(0.006)))[..., None]
    # spines: radiating lines, each a little different; drawn on colour and coverage canvases
    spine_rgb = _lerp((0.20, 0.07, 0.23), (0.32, 0.12, 0.34), t)
    spines = np.zeros(c.shape, np.float32)
    colour = np.zeros(c.shape + (3,), np.float32)
    count = int(rng.integers(140, 220))
    for _ in range(count):
        ang = float(rng.uniform(-np.pi, np.pi))
        r0 = test * float(rng.uniform(0.15, 0.9))
        r1 = test + (radius - test) * float(rng.uniform(0.45, 1.0))
        p0, p1 = (
            c.to_px(r0 * math.cos(ang), r0 * math.sin(ang)),
            c.to_px(r1 * math.cos(ang), r1 * math.sin(ang)),
        )
        shade = float(rng.uniform(0.7, 1.3))
        pts = tuple(int(v * 16) for v in p0), tuple(int(v * 16) for v in p1)
        width = 2 if rng.uniform() < 0.4 else 1
        cv2.line(spines, pts[0], pts[1], 1.0, width, cv2.LINE_AA, 4)
        cv2.line(
            colour,
            pts[0],
            pts[1],
            tuple(float(v) * shade for v in spine_rgb),
            width,
            cv2.LINE_AA,
            4,
        )
    spines = np.clip(spines, 0, 1)
    spine_col = colour / np.maximum(spines, 1e-3)[..., None]
    over_test = spines * (1.0 - 0.5 * test_cov)  # the test shows between the spines
    c.rgb[:] = c.rgb * (1 - over_test[..., None]) + spine_col * over_test[..., None]
    c.body[:] = np.maximum(test_cov, spines)
    c.height += spines * a.height_m * 0.15 * (r < radius)
    return finish(c, a.burial if buried else 0.0, shadow=0.4)


def paint_scallop(a: Animal, buried: bool = True) -> Sprite:
    half_l, half_w = a.length_m / 2, a.width_m / 2
    c = Canvas.make(half_l, half_w, 0.01, ANIMAL_M_PER_PX, a.look_seed)
    rng = c.rng
    # the hinge (umbo) is at -x, the fan opens towards +x
    cx, radius = 0.04 * a.length_m, 0.47 * a.length_m
    disc = radius * np.minimum(1.0, half_w / radius) - np.hypot((c.x - cx), (c.y) * radius / half_w)
    umbo_x = -0.42 * a.length_m
    ear = np.minimum(
        np.minimum(c.x - (-0.5 * a.length_m), (-0.36 * a.length_m) - c.x),
        0.26 * a.length_m - np.abs(c.y) - 0.9 * (c.x + 0.5 * a.length_m).clip(0),
    )
    shell = _smooth_edge(disc, 1.5 * c.m_per_px)
    ears = _smooth_edge(ear, 1.5 * c.m_per_px)
    c.body[:] = np.maximum(shell, ears)
    d = np.hypot(c.x - umbo_x, c.y)
    phi = np.arctan2(c.y, c.x - umbo_x)
    ribs = int(rng.integers(16, 24))
    rib = np.cos(phi * ribs * 2 * np.pi / np.radians(170))
    dome = np.clip(1 - (np.hypot(c.x - cx, c.y) / radius) ** 2, 0, 1)
    c.height[:] = a.height_m * (
        (np.sqrt(dome) + 0.12 * rib * dome) * shell + 0.15 * ears * (1 - shell)
    )
    t = 0.5 + 0.5 * a.tint
    base = _lerp((0.86, 0.77, 0.62), (0.90, 0.62, 0.50), t)
    rings = 1.0 - 0.06 * (np.cos(2 * np.pi * d / float(rng.uniform(0.003, 0.005))) > 0.6)
    rim = 1.0 - 0.25 * np.clip(1 - disc / 0.004, 0, 1) * shell
    tone = (1.0 + 0.10 * rib) * rings * rim * (1.0 + 0.06 * c.noise(0.01))
    tone = np.where(ears > shell, 0.9 * (1.0 + 0.05 * np.cos(60 * c.y / a.length_m * np.pi)), tone)
    c.rgb[:] = base * tone[..., None]
    return finish(c, a.burial if buried else 0.0, shadow=0.45)


def paint_stone(s: Stone) -> Sprite:
    c = Canvas.make(s.radius_m, s.radius_m, 0.008, STONE_M_PER_PX, s.look_seed)
    rng = c.rng
    theta = np.arctan2(c.y, c.x)
    bound = np.ones_like(theta)
    for k in range(2, 7):
        bound += (
            float(rng.uniform(0, 0.18)) / k * np.cos(k * theta + float(rng.uniform(0, 2 * np.pi)))
        )
    squash = float(rng.uniform(0.65, 1.0))
    r = np.hypot(c.x, c.y / squash)
    edge = s.radius_m * bound
    c.body[:] = _smooth_edge(edge - r, 1.5 * c.m_per_px)
    c.height[:] = (
        s.height_m * np.clip(1 - (r / edge) ** 2, 0, 1) ** 0.6 * (1 + 0.08 * c.noise(0.01))
    )
    grey = 0.42 * (1 + 0.25 * s.shade)
    warm = float(rng.uniform(-0.04, 0.06))
    base = np.array([grey + warm, grey + warm * 0.5, grey - warm * 0.3], np.float32)
    speck = 1.0 + 0.18 * c.noise(0.002) + 0.12 * c.noise(0.02)
    c.rgb[:] = base * speck[..., None]
    return finish(c, s.burial, shadow=0.55)


def _lookalike_stone(k: Lookalike, dark: tuple, light: tuple, buried: bool) -> Sprite:
    half_l, half_w = k.length_m / 2, k.width_m / 2
    if k.kind == "urchin_stone":  # the urchin's footprint counts its spines: the stone is less
        half_l = half_w = 0.75 * half_l
    c = Canvas.make(half_l, half_w, 0.008, ANIMAL_M_PER_PX, k.look_seed)
    rng = c.rng
    theta = np.arctan2(c.y * half_l / half_w, c.x)
    bound = np.ones_like(theta)
    for j in range(2, 6):
        bound += float(rng.uniform(0, 0.08)) / j * np.cos(j * theta + float(rng.uniform(0, 6.3)))
    r = np.hypot(c.x / half_l, c.y / half_w)
    c.body[:] = _smooth_edge((bound - r) * half_w, 1.5 * c.m_per_px)
    c.height[:] = k.height_m * np.clip(1 - (r / bound) ** 2, 0, 1) ** 0.6
    base = _lerp(dark, light, 0.5 + 0.5 * k.tint)
    speck = 1.0 + 0.15 * c.noise(0.002) + 0.12 * c.noise(0.015)
    c.rgb[:] = base * speck[..., None]
    return finish(c, k.burial if buried else 0.0, shadow=0.5)


def _empty_shell(k: Lookalike, buried: bool) -> Sprite:
    """Two fan-shaped valves hinged at the centre, opened flat: one each side of the hinge."""
    radius = 0.47 * k.length_m
    c = Canvas.make(k.length_m * 0.55, radius * 2.0, 0.008, ANIMAL_M_PER_PX, k.look_seed)
    rng = c.rng
    t = 0.5 + 0.5 * k.tint
    outside = _lerp((0.86, 0.77, 0.62), (0.90, 0.62, 0.50), t)
    inside = _lerp((0.93, 0.91, 0.86), (0.95, 0.88, 0.82), t)  # bare nacre: no mantle, no gills
    ribs = int(rng.integers(16, 24))
    for side, colour in ((-1.0, outside), (1.0, inside)):
        cy = side * radius * 0.98
        d = np.hypot(c.x, (c.y - cy) * 1.05)
        valve = _smooth_edge(radius - d, 1.5 * c.m_per_px) * (side * c.y > -0.02 * radius)
        phi = np.arctan2(c.y - side * 0.02 * radius, c.x)
        rib = np.cos(phi * ribs)
        dish = np.clip(1 - (d / radius) ** 2, 0, 1)
        # the upper valve's outside is domed; the lower shows its hollow inside (lit rim)
        h = k.height_m * (np.sqrt(dish) if side < 0 else 1.0 - np.sqrt(dish)) * valve
        c.height[:] = np.maximum(c.height, h + 0.1 * k.height_m * rib * valve)
        tone = (1.0 + (0.10 if side < 0 else 0.04) * rib) * (1.0 + 0.05 * c.noise(0.01))
        c.rgb[:] = np.where(valve[..., None] > c.body[..., None], colour * tone[..., None], c.rgb)
        c.body[:] = np.maximum(c.body, valve)
    return finish(c, k.burial if buried else 0.0, shadow=0.35)


def paint_lookalike(k: Lookalike, buried: bool = True) -> Sprite:
    if k.kind == "empty_shell":
        return _empty_shell(k, buried)
    if k.kind == "urchin_stone":
        return _lookalike_stone(k, (0.14, 0.09, 0.14), (0.24, 0.15, 0.24), buried)
    return _lookalike_stone(k, (0.11, 0.10, 0.08), (0.24, 0.19, 0.13), buried)


@lru_cache(maxsize=1024)
def lookalike_sprite(k: Lookalike, buried: bool = True) -> Sprite:
    """The look-alike's sprite (cached); ``buried=False`` once it has been moved."""
    return paint_lookalike(k, buried)


PAINTERS = {"sea_cucumber": paint_sea_cucumber, "urchin": paint_urchin, "scallop": paint_scallop}


@lru_cache(maxsize=2048)
def _animal_sprite(a: Animal, buried: bool) -> Sprite:
    return PAINTERS[a.species](a, buried)


def animal_sprite(a: Animal, buried: bool = True) -> Sprite:
    """The animal's sprite (cached); ``buried=False`` once it has been moved."""
    return _animal_sprite(a, buried)


@lru_cache(maxsize=4096)
def stone_sprite(s: Stone) -> Sprite:
    return paint_stone(s)


# Average colours (RGB 0..1) for objects too far or small to draw as sprites.
DOT_RGB = {
    "sea_cucumber": (0.16, 0.13, 0.10),
    "urchin": (0.20, 0.08, 0.22),
    "scallop": (0.80, 0.66, 0.52),
}


def stone_rgb(s: Stone) -> tuple[float, float, float]:
    g = 0.42 * (1 + 0.25 * s.shade) * 0.85
    return (g, g, g * 0.97)
