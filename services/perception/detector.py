"""Detectors: an image in, animals with species, confidence and pixel box out (pure).

``Detector`` is the interface (a learned detector replaces ``ColourDetector`` by implementing
``detect``). ``ColourDetector`` is classical OpenCV: it divides out the lamp's uneven light
(the image over its heavy blur), finds regions much darker or brighter than the sand around
them, and classifies each by colour and shape against the three species:

- sea cucumber: very dark, elongated (length / width >= 1.6);
- sea urchin: dark with a purple cast, round, a ragged outline (its spines);
- scallop: brighter than the sand, cream, round or fan-shaped;

with each species' size range on the seabed (the pixel scale from the camera height). Dark but
grey-blue roundish blobs are stones and are dropped; so is anything in the ``mask`` (the
vehicle's own arm and basket).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import cv2
import numpy as np

from services.perception.lookalike import BlobShape, LookalikeRules, blob_shape, lookalike

SIZE_M = {"sea_cucumber": (0.06, 0.32), "urchin": (0.045, 0.17), "scallop": (0.045, 0.18)}


@dataclass(frozen=True)
class PixelDetection:
    species: str
    confidence: float
    box_px: tuple[int, int, int, int]  # x, y, width, height
    center_px: tuple[float, float]
    length_px: float  # longest side of the rotated box
    width_px: float
    # a look-alike of ``species`` (lookalike.py): "stone" or "shell", not a target; else None
    rejected: str | None = None
    shape: BlobShape | None = None


class Detector(Protocol):
    """What perception runs on each frame."""

    name: str

    def detect(
        self, image_bgr: np.ndarray, m_per_px: float | None = None, mask: np.ndarray | None = None
    ) -> list[PixelDetection]:
        """Animals in a BGR image; ``m_per_px`` the seabed scale at the image centre (None:
        unknown, sizes unchecked); ``mask`` (uint8, nonzero = ignore) the vehicle's parts."""
        ...

    def detect_all(
        self, image_bgr: np.ndarray, m_per_px: float | None = None, mask: np.ndarray | None = None
    ) -> list[PixelDetection]:
        """``detect``'s animals and the look-alikes it rejected (``rejected`` set)."""
        ...


@dataclass
class ColourDetector:
    name: str = "colour"
    dark_ratio: float = 0.5  # darker than this times the local sand: a dark body
    # a shell: (blue - red) this far below the sand's (cream, not blue-grey) and (green - red)
    # below the sand's, and not dark; then the whole region warmer still on average. A pale
    # cream scallop is only a little warmer than the sand: with -7 / -5 / -11 / -8 its pixels
    # broke up and 12 of 33 rendered pale ones were not found (now 3); the sand's warm glare
    # that these let in has soft edges (``min_edge_contrast``)
    warm_br: float = -3.0
    warm_gr: float = -2.0
    warm_ratio: float = 0.7
    shell_br: float = -7.0
    shell_gr: float = -5.0
    round_aspect: float = 1.6  # dark and rounder than this: an urchin, else a sea cucumber
    body_ratio: float = 0.36  # a dark body is this dark on average (stones' shadows are not)
    min_area_px: int = 25
    # a shell's outline is sharp (its rim, its shadow); a warm glare of the sand is soft: the
    # 90th percentile of the grey gradient around it over its mean level. Measured on two
    # dives' frames (2026-12-22): scallops 0.73-1.37, glare the mission tried to pick
    # 0.09-0.63 (95 % under 0.35)
    min_edge_contrast: float = 0.6
    # its pixel sizes (windows, kernels, areas) are a 320 px wide image's: a wider frame is
    # looked at shrunk to this width (a 1280x720 frame at full size: precision and recall
    # under 0.2) and the detections scaled back
    work_width_px: int = 320
    background_px: int = 11  # median window on the 1/8 image: the sand's level around objects
    lookalikes: LookalikeRules = field(default_factory=LookalikeRules)

    def features(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Brightness over the sand's, and (green - red), (blue - red) minus the sand's."""
        # OpenCV's saturating uint8 arithmetic: the hot path's per-pixel work in a few passes
        b, g, r = cv2.split(img)
        grey = cv2.addWeighted(cv2.addWeighted(b, 0.5, r, 0.5, 0.0), 0.5, g, 0.5, 0.0)
        packed = cv2.merge(
            [grey, cv2.addWeighted(g, 1.0, r, -1.0, 128.0), cv2.addWeighted(b, 1.0, r, -1.0, 128.0)]
        )
        h, w = img.shape[:2]
        small = cv2.resize(packed, (max(w // 8, 8), max(h // 8, 8)), interpolation=cv2.INTER_AREA)
        med = cv2.medianBlur(small, max(self.background_px | 1, 3))
        bg = cv2.resize(med, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
        p = packed.astype(np.float32)
        return (
            (p[..., 0] + 8.0) / (bg[..., 0] + 8.0),
            p[..., 1] - bg[..., 1],
            p[..., 2] - bg[..., 2],
        )

    def detect(
        self, image_bgr: np.ndarray, m_per_px: float | None = None, mask: np.ndarray | None = None
    ) -> list[PixelDetection]:
        return [d for d in self.detect_all(image_bgr, m_per_px, mask) if d.rejected is None]

    def detect_all(
        self, image_bgr: np.ndarray, m_per_px: float | None = None, mask: np.ndarray | None = None
    ) -> list[PixelDetection]:
        img = np.asarray(image_bgr)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"expected a BGR uint8 image, got shape {img.shape} {img.dtype}")
        scale = img.shape[1] / self.work_width_px if self.work_width_px > 0 else 1.0
        if scale > 1.0:
            found = self._detect_all(*_shrunk(img, mask, scale), _scaled(m_per_px, scale))
            return [_enlarged(d, scale) for d in found]
        return self._detect_all(img, mask, m_per_px)

    def _detect_all(
        self, img: np.ndarray, mask: np.ndarray | None, m_per_px: float | None
    ) -> list[PixelDetection]:
        ratio, gr, br = self.features(img)
        keep = np.ones(img.shape[:2], bool) if mask is None else np.asarray(mask) == 0
        dark = (ratio < self.dark_ratio) & keep
        warm = (ratio > self.warm_ratio) & (br < self.warm_br) & (gr < self.warm_gr) & keep
        out: list[PixelDetection] = []
        for kind, binary in (("dark", dark), ("warm", warm)):
            binary = cv2.morphologyEx(
                binary.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)
            )
            binary = cv2.morphologyEx(binary, cv2.MORPH_CLOSE, np.ones((7, 7), np.uint8))
            count, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
            for i in range(1, count):
                if stats[i, cv2.CC_STAT_AREA] < self.min_area_px:
                    continue
                if kind == "warm" and edge_contrast(img, stats[i]) < self.min_edge_contrast:
                    continue  # a soft warm patch: sand in the light, not a shell
                det = self._classify(kind, labels, i, stats[i], ratio, gr, br, m_per_px)
                if det is not None:
                    out.append(det)
        return out

    def _classify(
        self,
        kind: str,
        labels: np.ndarray,
        index: int,
        stat: np.ndarray,
        ratio: np.ndarray,
        gr: np.ndarray,
        br: np.ndarray,
        m_per_px: float | None,
    ) -> PixelDetection | None:
        x, y, w, h = (int(v) for v in stat[:4])
        region = labels[y : y + h, x : x + w] == index
        area = float(stat[cv2.CC_STAT_AREA])
        contours, _ = cv2.findContours(
            region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
        )
        contour = max(contours, key=cv2.contourArea)
        (cx, cy), (rw, rh), _ = cv2.minAreaRect(contour)
        length, width = max(rw, rh), max(min(rw, rh), 1.0)
        aspect = length / width
        solidity = area / max(cv2.contourArea(cv2.convexHull(contour)), 1.0)
        blue = float(br[y : y + h, x : x + w][region].mean())
        green = float(gr[y : y + h, x : x + w][region].mean())
        level = float(ratio[y : y + h, x : x + w][region].mean())
        cut = x <= 0 or y <= 0 or x + w >= labels.shape[1] or y + h >= labels.shape[0]
        if kind == "dark":
            if level > self.body_ratio:
                return None  # only darkish: a stone's shadow, a dark patch of sand
            if aspect < self.round_aspect:
                species = "urchin"  # purple: bluer than red, like the sand around it is not
                conf = 0.5 + 0.25 * (blue > 4.0) + 0.25 * (aspect < 1.3)
                cx, cy = _centroid(region)
            else:
                species = "sea_cucumber"
                conf = (
                    0.5
                    + 0.25 * min((aspect - self.round_aspect) / 1.5, 1.0)
                    + 0.25 * (solidity > 0.8)
                )
                cx, cy = _ends_midpoint(contour)  # a bowed body: its centre is between its ends
        else:
            if aspect > 1.8 or solidity < 0.75 or blue > self.shell_br or green > self.shell_gr:
                return None
            species = "scallop"
            cx, cy = _centroid(region)
            conf = 0.5 + 0.25 * (aspect < 1.3) + 0.25 * min((self.warm_br - blue) / 10.0, 1.0)
        if m_per_px is not None and math.isfinite(m_per_px) and not cut:
            lo, hi = SIZE_M[species]
            if not lo <= length * m_per_px <= hi:
                return None
        conf = max(min(conf, 1.0), 0.0) * (0.7 if cut else 1.0)
        shape = blob_shape(region, contour, (ratio, gr, br), (x, y, w, h), self.lookalikes)
        return PixelDetection(
            species,
            round(conf, 3),
            (x, y, w, h),
            (x + cx, y + cy),
            length,
            width,
            rejected=lookalike(species, shape, self.lookalikes),
            shape=shape,
        )


def _shrunk(
    img: np.ndarray, mask: np.ndarray | None, scale: float
) -> tuple[np.ndarray, np.ndarray | None]:
    h, w = img.shape[:2]
    size = (max(round(w / scale), 1), max(round(h / scale), 1))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    if mask is None:
        return small, None
    # a pixel that is partly the vehicle is the vehicle
    vehicle = (np.asarray(mask) > 0).astype(np.uint8) * 255
    return small, cv2.resize(vehicle, size, interpolation=cv2.INTER_AREA)


def _scaled(m_per_px: float | None, scale: float) -> float | None:
    return None if m_per_px is None else m_per_px * scale


def _enlarged(d: PixelDetection, scale: float) -> PixelDetection:
    """A detection on the shrunk image in the frame's own pixels."""
    x, y, w, h = d.box_px
    box = (
        int(math.floor(x * scale)),
        int(math.floor(y * scale)),
        int(math.ceil(w * scale)),
        int(math.ceil(h * scale)),
    )
    centre = ((d.center_px[0] + 0.5) * scale - 0.5, (d.center_px[1] + 0.5) * scale - 0.5)
    return replace(
        d, box_px=box, center_px=centre, length_px=d.length_px * scale, width_px=d.width_px * scale
    )


def edge_contrast(img: np.ndarray, stat: np.ndarray, margin_px: int = 2) -> float:
    """How sharp a blob's edges are: the 90th percentile of the grey level's gradient (Sobel)
    in its box and a margin around it, over the box's mean grey level."""
    x, y, w, h = (int(v) for v in stat[:4])
    y0, x0 = max(y - margin_px, 0), max(x - margin_px, 0)
    roi = img[y0 : y + h + margin_px, x0 : x + w + margin_px]
    grey = cv2.cvtColor(roi, cv2.COLOR_BGR2GRAY).astype(np.float32)
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    return float(np.percentile(cv2.magnitude(gx, gy), 90)) / max(float(grey.mean()), 1.0)


def _ends_midpoint(contour: np.ndarray) -> tuple[float, float]:
    """The midpoint of a long shape's two ends (the extreme points along its main axis)."""
    pts = contour.reshape(-1, 2).astype(np.float64)
    centre = pts.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((pts - centre).T))
    along = (pts - centre) @ vecs[:, -1]
    order = along.argsort()
    k = max(len(pts) // 40, 1)  # a few points at each end, against a single wart
    mid = (pts[order[:k]].mean(axis=0) + pts[order[-k:]].mean(axis=0)) / 2
    return float(mid[0]), float(mid[1])


def _centroid(region: np.ndarray) -> tuple[float, float]:
    """The centroid of a region (its spines' ragged outline averages out)."""
    m = cv2.moments(region.astype(np.uint8), True)
    return float(m["m10"] / m["m00"]), float(m["m01"] / m["m00"])


DETECTORS = {"colour": ColourDetector}


def make_detector(name: str, lookalikes: LookalikeRules | None = None) -> Detector:
    """The detector called ``name``, with the look-alike rule's thresholds (default: its own)."""
    try:
        cls = DETECTORS[name]
    except KeyError:
        raise ValueError(f"unknown detector {name!r} (known: {', '.join(DETECTORS)})") from None
    return cls() if lookalikes is None else cls(lookalikes=lookalikes)


def seabed_m_per_px(k: np.ndarray, camera_height_m: float) -> float:
    """Seabed metres per pixel at the centre of a straight-down camera this high."""
    return camera_height_m / float(k[0, 0]) if math.isfinite(camera_height_m) else math.nan
