"""The digital fovea (Section V-A, Fig. 10): concentric image patches around a fixation.

A fixation at cell k looks through patches of 21, 15, 9 and 3 cells centred on k and
clamped inside the grid; every patch is shrunk to one common size and searched by the
detector; the raw boxes are mapped back to image pixels and counted per cell by their
centres, capped at ``C_max`` (Fig. 11). The 21-cell patch is the whole image, and clamped
patches repeat across fixations: :class:`FovealView` computes each distinct patch once per
image and caches its boxes and counts.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import cv2
import numpy as np

from .detectors import Detector
from .grid import Grid, Rect
from .results import Patch

if TYPE_CHECKING:  # pragma: no cover
    from .model import EyeModel
    from .results import SearchResult

PAPER_SCALES = (21, 15, 9, 3)
"""Patch sides in grid cells (Section V-E)."""
PAPER_MIN_PATCH = (60, 45)
"""Smallest patch (long side, short side) in pixels that is still used (Section V-E)."""
C_MAX = 9
"""Count cap per cell (Section V-C)."""


@dataclass(frozen=True)
class FoveaOptions:
    """Geometry of the digital fovea.

    Parameters
    ----------
    scales : tuple of int
        Patch sides in cells, largest first; the largest should equal the grid side.
    min_patch : (int, int)
        ``(long, short)`` side in pixels: while the smallest patch is under this (compared
        with the image's orientation), that scale is dropped and the common size grows to
        the next scale's (the paper's rule).
    count_cap : int
        ``C_max``: counts per cell are clipped here.
    restrict_sizes : bool
        Give each patch only the face sizes it is responsible for: a patch's boxes are
        limited to faces too small to be found in the next coarser patch (times
        ``size_overlap``). Not in the paper; cuts detector work on the finer patches.
    size_overlap : float
        Margin (>= 1) on the handover between scales when ``restrict_sizes``.
    """

    scales: tuple[int, ...] = PAPER_SCALES
    min_patch: tuple[int, int] = PAPER_MIN_PATCH
    count_cap: int = C_MAX
    restrict_sizes: bool = False
    size_overlap: float = 1.25

    def __post_init__(self) -> None:
        if not self.scales or list(self.scales) != sorted(self.scales, reverse=True):
            raise ValueError(f"scales must be non-empty and decreasing, got {self.scales}")
        if any(s < 1 or s % 2 == 0 for s in self.scales):
            raise ValueError(f"scales must be odd positive cell counts, got {self.scales}")
        if self.count_cap < 1:
            raise ValueError("count_cap must be >= 1")
        if self.size_overlap < 1.0:
            raise ValueError("size_overlap must be >= 1")

    def to_dict(self) -> dict:
        return {
            "scales": list(self.scales),
            "min_patch": list(self.min_patch),
            "count_cap": self.count_cap,
            "restrict_sizes": self.restrict_sizes,
            "size_overlap": self.size_overlap,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "FoveaOptions":
        return cls(
            scales=tuple(d["scales"]),
            min_patch=tuple(d["min_patch"]),
            count_cap=int(d["count_cap"]),
            restrict_sizes=bool(d.get("restrict_sizes", False)),
            size_overlap=float(d.get("size_overlap", 1.25)),
        )


@dataclass(frozen=True)
class FoveaPlan:
    """The fovea laid over one image size.

    Attributes
    ----------
    grid : Grid
    scales : tuple of int
        The scales in use, largest first (the paper's 60 x 45 rule applied).
    common_size : (w, h)
        The size every patch is shrunk to.
    max_face : tuple of int
        Per scale, the largest box side (pixels of the shrunk patch) to detect; 0 = no limit.
    """

    grid: Grid
    scales: tuple[int, ...]
    common_size: tuple[int, int]
    max_face: tuple[int, ...]

    def patch_span(self, scale: int, col: int, row: int) -> tuple[int, int]:
        """Top-left cell ``(col0, row0)`` of the ``scale``-cell patch centred on a cell,
        clamped inside the grid."""
        n = self.grid.n
        half = scale // 2
        return (
            int(np.clip(col - half, 0, n - scale)),
            int(np.clip(row - half, 0, n - scale)),
        )

    def patch_rect(self, scale: int, col: int, row: int) -> Rect:
        """Pixel rectangle of a patch (see :meth:`patch_span`)."""
        c0, r0 = self.patch_span(scale, col, row)
        return self.grid.span_rect(c0, c0 + scale, r0, r0 + scale)

    def patches(self, col: int, row: int) -> tuple[Patch, ...]:
        """The fixation's patches, largest first."""
        return tuple(Patch(self.patch_rect(s, col, row), s) for s in self.scales)

    @property
    def n_distinct_patches(self) -> int:
        """How many distinct patches all fixations of an image use."""
        return sum((self.grid.n - s + 1) ** 2 for s in self.scales)


def plan_fovea(width: int, height: int, options: FoveaOptions, n: int, window: tuple[int, int] | None) -> FoveaPlan:
    """Apply the paper's size rule to one image size (Section V-E).

    The common size is the pixel size of the smallest patch; while that is under
    ``options.min_patch`` (long, short -- matched to the image's orientation) the smallest
    scale is dropped and the common size grows to the next scale's.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    options : FoveaOptions
    n : int
        Grid side.
    window : (w, h) or None
        The detector's smallest box, for ``restrict_sizes`` (``None``: no size limits,
        for callers that only need the geometry).
    """
    grid = Grid(width, height, n)
    long_px, short_px = options.min_patch
    need_w, need_h = (long_px, short_px) if width >= height else (short_px, long_px)
    scales = [s for s in options.scales if s <= n] or [n]

    def size_of(s: int) -> tuple[int, int]:
        return max(1, round(width * s / n)), max(1, round(height * s / n))

    while len(scales) > 1:
        w, h = size_of(scales[-1])
        if w >= need_w and h >= need_h:
            break
        scales.pop()
    common = size_of(scales[-1])
    max_face = [0] * len(scales)
    if options.restrict_sizes and window is not None:
        win = max(window)
        for i in range(1, len(scales)):
            # shrink factors of this patch and the next coarser one; a face larger than
            # win * f_coarse (image px) is already seen by the coarser patch.
            ratio = scales[i - 1] / scales[i]
            max_face[i] = int(np.ceil(win * ratio * options.size_overlap))
    return FoveaPlan(grid, tuple(scales), common, tuple(max_face))


@dataclass(frozen=True)
class PatchLook:
    """What the detector saw in one patch: boxes in image pixels and counts per cell."""

    patch: Patch
    boxes: np.ndarray  # (m, 4) float64, image pixels
    counts: np.ndarray  # (n, n) int32, uncapped


class FovealView:
    """One image seen through the fovea: computes each distinct patch at most once.

    Parameters
    ----------
    gray : (H, W) uint8
    plan : FoveaPlan
    detector : Detector
    count_cap : int
    """

    def __init__(self, gray: np.ndarray, plan: FoveaPlan, detector: Detector, count_cap: int = C_MAX) -> None:
        self.gray = gray
        self.plan = plan
        self.detector = detector
        self.count_cap = count_cap
        self._cache: dict[tuple[int, int, int], PatchLook] = {}
        self.detector_pixels = 0

    @property
    def looks(self) -> list[PatchLook]:
        """Every patch computed so far, in order of computation."""
        return list(self._cache.values())

    def look_patch(self, scale_index: int, col: int, row: int) -> PatchLook:
        """Detect in one patch (cached by its clamped position)."""
        plan = self.plan
        scale = plan.scales[scale_index]
        c0, r0 = plan.patch_span(scale, col, row)
        key = (scale, c0, r0)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        rect = plan.grid.span_rect(c0, c0 + scale, r0, r0 + scale)
        crop = self.gray[rect.y : rect.y + rect.h, rect.x : rect.x + rect.w]
        cw, ch = plan.common_size
        if (rect.w, rect.h) != (cw, ch):
            crop = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_AREA)
        boxes = self.detector.detect(crop, max_size=plan.max_face[scale_index]).astype(float)
        self.detector_pixels += cw * ch
        if len(boxes):
            sx, sy = rect.w / cw, rect.h / ch
            boxes = boxes * np.array([sx, sy, sx, sy]) + np.array([rect.x, rect.y, 0.0, 0.0])
        look = PatchLook(Patch(rect, scale), boxes, plan.grid.count_boxes(boxes))
        self._cache[key] = look
        return look

    def look(self, col: int, row: int) -> tuple[np.ndarray, list[PatchLook]]:
        """Fixate a cell.

        Returns
        -------
        counts : (n, n) int32
            Boxes per cell summed over the fixation's patches, capped at ``count_cap``.
        looks : list of PatchLook
            The fixation's patches, largest first.
        """
        looks = [self.look_patch(i, col, row) for i in range(len(self.plan.scales))]
        counts = np.minimum(sum(lk.counts for lk in looks), self.count_cap).astype(np.int32)
        return counts, looks

    def all_patch_counts(self) -> dict[tuple[int, int, int], np.ndarray]:
        """Compute every distinct patch; ``{(scale, col0, row0): (n, n) counts}`` (for fitting)."""
        n = self.plan.grid.n
        for i, s in enumerate(self.plan.scales):
            for r0 in range(n - s + 1):
                for c0 in range(n - s + 1):
                    self.look_patch(i, c0 + s // 2, r0 + s // 2)
        return {k: v.counts for k, v in self._cache.items()}

    def boxes(self) -> np.ndarray:
        """(m, 4) float64: all distinct boxes seen so far, image pixels."""
        arrs = [lk.boxes for lk in self._cache.values() if len(lk.boxes)]
        return np.concatenate(arrs) if arrs else np.zeros((0, 4))


def fixation_counts(plan: FoveaPlan, patch_counts: dict[tuple[int, int, int], np.ndarray], cap: int) -> np.ndarray:
    """Counts for every fixation from per-patch counts.

    Returns
    -------
    (n*n, n, n) int32
        ``out[k]`` is the capped observation when fixating cell k (row-major).
    """
    n = plan.grid.n
    out = np.zeros((n * n, n, n), np.int32)
    for k in range(n * n):
        row, col = divmod(k, n)
        for s in plan.scales:
            c0, r0 = plan.patch_span(s, col, row)
            out[k] += patch_counts[(s, c0, r0)]
    np.minimum(out, cap, out=out)
    return out


def reconstruct(gray: np.ndarray, model: "EyeModel", result: "SearchResult") -> np.ndarray:
    """What the eye actually saw (Fig. 10, bottom): every patch of the search shrunk to the
    common size and blown back up, finer patches drawn over coarser ones.

    Parameters
    ----------
    gray : (H, W) uint8
    model : EyeModel
    result : SearchResult
        Its trace gives the patches.

    Returns
    -------
    (H, W) uint8
    """
    h, w = gray.shape
    plan = plan_fovea(w, h, model.fovea, model.grid_size, window=None)
    cw, ch = plan.common_size
    canvas = np.full_like(gray, 127)
    # each distinct patch once, coarsest first, so finer ones are drawn over coarser ones
    patches = sorted({p.rect: p for f in result.fixations for p in f.patches}.values(), key=lambda p: -p.cells)
    for p in patches:
        r = p.rect
        if r.w < 1 or r.h < 1:
            continue
        crop = gray[r.y : r.y + r.h, r.x : r.x + r.w]
        small = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_AREA)
        canvas[r.y : r.y + r.h, r.x : r.x + r.w] = cv2.resize(small, (r.w, r.h), interpolation=cv2.INTER_LINEAR)
    return canvas
