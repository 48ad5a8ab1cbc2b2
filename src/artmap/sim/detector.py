"""The simulated instance-segmentation network (it stands in for YOLACT).

It works on the ground-truth instance ids of a rendered frame: an object is
detected with a probability that grows with its visible pixel area (small,
far and occluded objects are missed), its mask is perturbed (boundary
erosion/dilation, bleed onto the background on one side), its class may be
confused, and false detections appear on the background. The output is the
same :class:`artmap.core.types.Detection` a real network produces, plus the
ground-truth object id behind each detection (0 for a false positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from artmap.core.types import Detection
from artmap.sim.profile import DetectorModel

_CROSS = ndimage.generate_binary_structure(2, 1)


@dataclass(frozen=True, slots=True)
class SimDetection:
    """A detection and the true object it came from (0: a false positive)."""

    detection: Detection
    object_id: int
    visible_px: int


class SimulatedDetector:
    """Detections from ground-truth instance ids.

    Args:
        model: the detector parameters of the profile.
        classes: class of every object id (ids >= 1).
        rng: random stream (per run, so runs are reproducible).
    """

    def __init__(
        self, model: DetectorModel, classes: dict[int, str], rng: np.random.Generator
    ) -> None:
        self.model = model
        self.classes = dict(classes)
        self.rng = rng
        names = sorted(set(classes.values()))
        self.class_names = names
        self.confuser: dict[int, str] = {}
        for oid in sorted(classes):
            others = [c for c in names if c != classes[oid]]
            if others and rng.random() < model.confusable_objects:
                self.confuser[oid] = others[int(rng.integers(len(others)))]

    def probability(self, area_px: float) -> float:
        """Detection probability of an object with ``area_px`` visible pixels."""
        m = self.model
        if area_px < m.min_area_px:
            return 0.0
        return m.p_max / (1.0 + (m.area_50_px / area_px) ** m.area_slope)

    def detect(self, ids: np.ndarray) -> list[SimDetection]:
        """Run the "network" on one frame's (H, W) instance ids."""
        m, rng = self.model, self.rng
        counts = np.bincount(ids[ids > 0].ravel())
        out: list[SimDetection] = []
        for oid_np in np.flatnonzero(counts):
            oid = int(oid_np)
            area = int(counts[oid])
            if oid not in self.classes or rng.random() >= self.probability(area):
                continue
            mask = self._mask(ids, oid)
            if mask is None:
                continue
            cls = self.classes[oid]
            if oid in self.confuser and rng.random() < m.confusion_rate:
                cls = self.confuser[oid]
            elif m.random_confusion > 0 and rng.random() < m.random_confusion:
                others = [c for c in self.class_names if c != cls]
                if others:
                    cls = others[int(rng.integers(len(others)))]
            score = float(
                np.clip(0.55 + 0.4 * self.probability(area) + rng.normal(0, 0.05), 0.05, 0.99)
            )
            out.append(SimDetection(Detection(cls, score, mask, _box(mask)), oid, area))
        if m.false_positives > 0 and self.class_names:
            for _ in range(int(rng.poisson(m.false_positives))):
                fp = self._false_positive(ids)
                if fp is not None:
                    out.append(fp)
        return out

    def _mask(self, ids: np.ndarray, oid: int) -> np.ndarray | None:
        m, rng = self.model, self.rng
        H, W = ids.shape
        rows, cols = np.nonzero(ids == oid)
        pad = max(m.bleed_px, abs(m.boundary_px[0]), abs(m.boundary_px[1])) + 2
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, H)
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, W)
        crop = ids[r0:r1, c0:c1] == oid
        k = int(rng.integers(m.boundary_px[0], m.boundary_px[1] + 1))
        if k > 0:
            crop = ndimage.binary_dilation(crop, _CROSS, iterations=k)
        elif k < 0:
            eroded = ndimage.binary_erosion(crop, _CROSS, iterations=-k)
            if eroded.sum() >= 0.3 * crop.sum():
                crop = eroded
        if m.bleed_px > 0 and rng.random() < m.bleed_probability:
            b = int(rng.integers(1, m.bleed_px + 1))
            grown = ndimage.binary_dilation(crop, _CROSS, iterations=b)
            rr, cc = np.nonzero(crop)
            if len(rr):
                theta = rng.uniform(0, 2 * math.pi)
                yy, xx = np.mgrid[0 : crop.shape[0], 0 : crop.shape[1]]
                side = (xx - cc.mean()) * math.cos(theta) + (yy - rr.mean()) * math.sin(theta) > 0
                crop = crop | (grown & side)
        if not crop.any():
            return None
        mask = np.zeros((H, W), dtype=bool)
        mask[r0:r1, c0:c1] = crop
        return mask

    def _false_positive(self, ids: np.ndarray) -> SimDetection | None:
        m, rng = self.model, self.rng
        H, W = ids.shape
        u, v = int(rng.integers(W)), int(rng.integers(H))
        if ids[v, u] != 0:
            return None
        a = int(rng.integers(m.fp_size_px[0], m.fp_size_px[1] + 1))
        b = int(rng.integers(m.fp_size_px[0], m.fp_size_px[1] + 1))
        r0, r1 = max(v - b, 0), min(v + b + 1, H)
        c0, c1 = max(u - a, 0), min(u + a + 1, W)
        yy, xx = np.mgrid[r0:r1, c0:c1]
        blob = ((xx - u) / a) ** 2 + ((yy - v) / b) ** 2 <= 1.0
        blob &= ids[r0:r1, c0:c1] == 0
        if blob.sum() < m.min_area_px:
            return None
        mask = np.zeros((H, W), dtype=bool)
        mask[r0:r1, c0:c1] = blob
        cls = self.class_names[int(rng.integers(len(self.class_names)))]
        score = float(rng.uniform(0.3, 0.8))
        return SimDetection(Detection(cls, score, mask, _box(mask)), 0, 0)


def _box(mask: np.ndarray) -> tuple[float, float, float, float]:
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return (float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1))
