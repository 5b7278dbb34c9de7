"""Looking through the fovea: the detector on each patch of a fixation, counts per cell.

The 21-cell patch is the whole image, and clamped patches repeat across fixations:
:class:`FovealView` computes each distinct patch once per image and caches its boxes and
counts (Section V-A, Fig. 11). The geometry comes from :mod:`service.eye.fovea`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import symbols
from .detectors import Detector
from .fovea import C_MAX, REFINE_CONTEXT, FoveaPlan
from .grid import Rect
from .images import ReducedImage
from .results import Patch


@dataclass(frozen=True)
class PatchLook:
    """What the detector saw in one patch.

    Attributes
    ----------
    patch : Patch
    boxes : (m, 4) float64
        Image pixels.
    scores : (m,) float64
        The detector's confidences (1.0 for a detector without scores).
    counts : (n, n) int32
        Boxes per cell, uncapped.
    best : (n, n) float64 or None
        Highest score per cell (0 where there is no box); only computed for an alphabet
        with confidence bins (``None`` otherwise: the count alphabet never reads it).
    """

    patch: Patch
    boxes: np.ndarray
    scores: np.ndarray
    counts: np.ndarray
    best: np.ndarray | None


def detect_scored(detector: Detector, gray: np.ndarray, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The detector's boxes ``(m, 4)`` and scores ``(m,) float64``, shaped even when empty."""
    boxes, scores = detector.detect_scored(gray, max_size=max_size)
    return np.asarray(boxes).reshape(-1, 4), np.asarray(scores, float).reshape(-1)


class FovealView:
    """One image seen through the fovea: computes each distinct patch at most once.

    Parameters
    ----------
    image : (H, W) uint8 or ReducedImage
        The image at full resolution, or decoded at a reduction (then ``plan`` is laid
        over its full-resolution size and patches are cut from the reduced pixels).
    plan : FoveaPlan
    detector : Detector
    count_cap : int
    confidence_bins : tuple of float
        The observation alphabet (see :mod:`service.eye.symbols`).
    """

    def __init__(
        self,
        image: np.ndarray | ReducedImage,
        plan: FoveaPlan,
        detector: Detector,
        count_cap: int = C_MAX,
        confidence_bins: tuple[float, ...] = (),
    ) -> None:
        self.image = image if isinstance(image, ReducedImage) else ReducedImage.full(image)
        self.plan = plan
        self.detector = detector
        self.count_cap = count_cap
        self.confidence_bins = tuple(confidence_bins)
        self._cache: dict[tuple[int, int, int], PatchLook] = {}
        self.detector_pixels = 0

    @property
    def looks(self) -> list[PatchLook]:
        """Every patch computed so far, in order of computation."""
        return list(self._cache.values())

    def _key(self, scale_index: int, col: int, row: int) -> tuple[int, int, int]:
        scale = self.plan.scales[scale_index]
        c0, r0 = self.plan.patch_span(scale, col, row)
        return scale, c0, r0

    def patch_symbols(self, look: PatchLook) -> np.ndarray:
        """(n, n) int32: one patch's own symbols (its boxes alone, in this view's alphabet)."""
        return observe([look], self.count_cap, self.confidence_bins)

    def keys(self, col: int, row: int) -> list[tuple[int, int, int]]:
        """The distinct patches ``(scale, col0, row0)`` a fixation at ``(col, row)`` looks
        through, largest first (no detection is run)."""
        return [self._key(i, col, row) for i in range(len(self.plan.scales))]

    def look_patch(self, scale_index: int, col: int, row: int) -> PatchLook:
        """Detect in one patch (cached by its clamped position)."""
        plan = self.plan
        key = self._key(scale_index, col, row)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        scale, c0, r0 = key
        rect = plan.grid.span_rect(c0, c0 + scale, r0, r0 + scale)
        crop = self.image.crop(rect)
        cw, ch = plan.sizes[scale_index]
        if crop.shape != (ch, cw):
            up = crop.shape[0] < ch or crop.shape[1] < cw
            crop = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_LINEAR if up else cv2.INTER_AREA)
        boxes, scores = detect_scored(self.detector, crop, max_size=plan.max_face[scale_index])
        boxes = boxes.astype(float)
        self.detector_pixels += cw * ch
        if len(boxes):
            sx, sy = rect.w / cw, rect.h / ch
            boxes = boxes * np.array([sx, sy, sx, sy]) + np.array([rect.x, rect.y, 0.0, 0.0])
        g = plan.grid
        best = g.max_per_cell(boxes, scores) if self.confidence_bins else None
        look = PatchLook(Patch(rect, scale, (cw, ch)), boxes, scores, g.count_boxes(boxes), best)
        self._cache[key] = look
        return look

    def look(self, col: int, row: int) -> tuple[np.ndarray, list[PatchLook]]:
        """Fixate a cell.

        Returns
        -------
        symbols : (n, n) int32
            The observation: per cell, the symbol of the boxes summed over the fixation's
            patches (the capped count, or count x best-score bin).
        looks : list of PatchLook
            The fixation's patches, largest first.
        """
        looks = [self.look_patch(i, col, row) for i in range(len(self.plan.scales))]
        return observe(looks, self.count_cap, self.confidence_bins), looks

    def all_patch_looks(self) -> dict[tuple[int, int, int], PatchLook]:
        """Compute every distinct patch; ``{(scale, col0, row0): PatchLook}`` (for fitting)."""
        n = self.plan.grid.n
        for i, s in enumerate(self.plan.scales):
            for r0 in range(n - s + 1):
                for c0 in range(n - s + 1):
                    self.look_patch(i, c0 + s // 2, r0 + s // 2)
        return dict(self._cache)

    def look_closer(self, box: Rect, cap: tuple[int, int] | None = None) -> tuple[Rect, float] | None:
        """Foveal refinement: detect in a square :data:`REFINE_CONTEXT` times ``box``'s size around it, at the
        finest resolution the image has (shrunk to fit ``cap`` = ``(long, short)`` if
        larger), and return the best-scoring box whose centre lies inside ``box`` (image
        pixels) with its score, or ``None`` if there is none.
        """
        W, H = self.image.width, self.image.height
        side = REFINE_CONTEXT * max(box.w, box.h, max(self.detector.window))
        cx, cy = box.center
        x0, y0 = int(max(0, round(cx - side / 2))), int(max(0, round(cy - side / 2)))
        x1, y1 = int(min(W, round(cx + side / 2))), int(min(H, round(cy + side / 2)))
        if x1 - x0 < 2 or y1 - y0 < 2:
            return None
        rect = Rect(x0, y0, x1 - x0, y1 - y0)
        crop = self.image.crop(rect)
        ch, cw = crop.shape
        if cap is not None:
            lim_w, lim_h = cap if cw >= ch else cap[::-1]
            f = max(1.0, cw / lim_w, ch / lim_h)
            if f > 1.0:
                cw, ch = max(1, round(cw / f)), max(1, round(ch / f))
                crop = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_AREA)
        boxes, scores = detect_scored(self.detector, np.ascontiguousarray(crop))
        self.detector_pixels += cw * ch
        if not len(boxes):
            return None
        sx, sy = rect.w / cw, rect.h / ch
        b = boxes.astype(float) * np.array([sx, sy, sx, sy]) + np.array([rect.x, rect.y, 0.0, 0.0])
        bx, by = b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2
        inside = (bx >= box.x) & (bx < box.x + box.w) & (by >= box.y) & (by < box.y + box.h)
        if not inside.any():
            return None
        i = int(np.argmax(np.where(inside, scores, -np.inf)))
        x, y, w, h = b[i]
        return Rect(int(round(x)), int(round(y)), int(round(w)), int(round(h))), float(scores[i])

    def best_score(self, cell: tuple[int, int]) -> float:
        """The best detector score among the boxes seen so far whose centres lie in ``cell``
        ``(col, row)``; 0 when there is none (a detector without scores gives 1 per box).
        Each patch's :attr:`PatchLook.best` where its alphabet kept it, else the same
        per-cell maximum (:meth:`~service.eye.grid.Grid.max_per_cell`) of its boxes."""
        col, row = cell
        grid = self.plan.grid
        return max((float((lk.best if lk.best is not None else grid.max_per_cell(lk.boxes, lk.scores))[row, col])
                    for lk in self._cache.values() if len(lk.boxes)), default=0.0)

    def boxes(self) -> np.ndarray:
        """(m, 4) float64: all distinct boxes seen so far, image pixels."""
        arrs = [lk.boxes for lk in self._cache.values() if len(lk.boxes)]
        return np.concatenate(arrs) if arrs else np.zeros((0, 4))


def observe(looks: list[PatchLook], count_cap: int, confidence_bins: tuple[float, ...] = ()) -> np.ndarray:
    """(n, n) int32: a fixation's symbols from its patches' boxes (see :func:`symbols.encode`)."""
    counts = sum(lk.counts for lk in looks)
    best = np.maximum.reduce([lk.best for lk in looks]) if confidence_bins else None
    return symbols.encode(counts, best, count_cap, confidence_bins)


def fixation_symbols(
    plan: FoveaPlan,
    looks: dict[tuple[int, int, int], PatchLook],
    count_cap: int,
    confidence_bins: tuple[float, ...] = (),
) -> np.ndarray:
    """The observation at every fixation, from the per-patch looks.

    Returns
    -------
    (n*n, n, n) int32
        ``out[k]`` is the symbols when fixating cell k (row-major).
    """
    n = plan.grid.n
    out = np.zeros((n * n, n, n), np.int32)
    for k in range(n * n):
        row, col = divmod(k, n)
        fix = [looks[(s, *plan.patch_span(s, col, row))] for s in plan.scales]
        out[k] = observe(fix, count_cap, confidence_bins)
    return out
