"""The digital fovea (Section V-A, Fig. 10): concentric image patches around a fixation.

A fixation at cell k looks through patches of 21, 15, 9 and 3 cells centred on k and
clamped inside the grid; every patch is shrunk to one common size and searched by the
detector; the raw boxes are mapped back to image pixels and counted per cell by their
centres, capped at ``C_max`` (Fig. 11). This module is the geometry: the options and the
plan of which rectangles a fixation looks at; :mod:`service.eye.foveal_view` does the looking.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import symbols
from .grid import Grid, Rect
from .results import Patch

PAPER_SCALES = (21, 15, 9, 3)
"""Patch sides in grid cells (Section V-E)."""
PAPER_MIN_PATCH = (60, 45)
"""Smallest patch (long side, short side) in pixels that is still used (Section V-E)."""
C_MAX = 9
"""Count cap per cell (Section V-C)."""
DEFAULT_WINDOW = 20
"""Detector window (px) the bounded-glimpse rule assumes when none is given (the cascade's)."""
MIN_PATCH_SIDE = 8
"""Smallest side (px) ``max_patch`` may give a glimpse."""
REFINE_CONTEXT = 1.5
"""Side of the refinement look, in face sides (the face plus a quarter of its size around)."""


@dataclass(frozen=True)
class FoveaOptions:
    """Geometry of the digital fovea and its observation alphabet.

    Parameters
    ----------
    scales : tuple of int
        Patch sides in cells, largest first; the largest should equal the grid side.
    min_patch : (int, int)
        ``(long, short)`` side in pixels: while the smallest patch is under this (compared
        with the image's orientation), that scale is dropped and the common size grows to
        the next scale's (the paper's rule; used when ``max_patch`` is ``None``).
    count_cap : int
        ``C_max``: counts per cell are clipped here.
    restrict_sizes : bool
        Give each patch only the face sizes it is responsible for: a patch's boxes are
        limited to faces too small to be found in the next coarser patch (times
        ``size_overlap``). Not in the paper; cuts detector work on the finer patches.
    size_overlap : float
        Margin (>= 1) on the handover between scales when ``restrict_sizes``.
    max_patch : (int, int) or None
        ``(long, short)``: the bounded-glimpse rule (not in the paper). Every patch is
        rendered no larger than this (matched to the image's orientation; with
        ``input_multiple`` > 1, no larger than this rounded up to that multiple) and no finer than
        needed to show a ``min_face_px`` face at the detector's window; scales are used
        coarsest first and stop at the first that resolves ``min_face_px`` (finer ones add
        nothing). The cost of a fixation is then bounded whatever the image size.
        ``None``: the paper's rule (one common size, the smallest patch at full resolution).
    min_face_px : int
        With ``max_patch``: the smallest face side, in image pixels, the search must still
        be able to find. Smaller faces may be missed.
    confidence_bins : tuple of float
        Lower edges of detector-score bins for the observation alphabet
        (:mod:`service.eye.symbols`); empty = the paper's count alphabet.
    input_multiple : int
        With ``max_patch``: the detector works on its input padded to a multiple of this
        many pixels in each direction, so its cost is that of the padded size
        (libfacedetection's CNN: 32, measured in docs/tracking.md, "The CNN's padded
        input"). A patch is then rendered at the finest resolution whose rendering still
        fits the padded size the bounded rule's rendering needs: the padding is spent on
        resolution instead of on zeros, at the same cost. 1: no padding (the cascade).
    align_tolerance : float
        With ``input_multiple`` > 1: a patch may also be rendered up to this fraction
        coarser than the bounded rule says, when that reaches a smaller padded size (the
        cheapest such size is taken, at its finest resolution). 0: never coarser.
    """

    scales: tuple[int, ...] = PAPER_SCALES
    min_patch: tuple[int, int] = PAPER_MIN_PATCH
    count_cap: int = C_MAX
    restrict_sizes: bool = False
    size_overlap: float = 1.25
    max_patch: tuple[int, int] | None = None
    min_face_px: int = 24
    confidence_bins: tuple[float, ...] = ()
    input_multiple: int = 1
    align_tolerance: float = 0.0

    def __post_init__(self) -> None:
        if not self.scales or list(self.scales) != sorted(self.scales, reverse=True):
            raise ValueError(f"scales must be non-empty and decreasing, got {self.scales}")
        if any(s < 1 or s % 2 == 0 for s in self.scales):
            raise ValueError(f"scales must be odd positive cell counts, got {self.scales}")
        if self.count_cap < 1:
            raise ValueError("count_cap must be >= 1")
        if self.size_overlap < 1.0:
            raise ValueError("size_overlap must be >= 1")
        if self.max_patch is not None and (len(self.max_patch) != 2 or min(self.max_patch) < MIN_PATCH_SIDE or self.max_patch[0] < self.max_patch[1]):
            raise ValueError(
                f"max_patch must be (long, short) with long >= short >= {MIN_PATCH_SIDE}, got {self.max_patch}"
            )
        if self.min_face_px < 1:
            raise ValueError("min_face_px must be >= 1")
        if self.input_multiple < 1:
            raise ValueError("input_multiple must be >= 1")
        if self.align_tolerance < 0:
            raise ValueError("align_tolerance must be >= 0")
        symbols.check_bins(self.confidence_bins)

    @property
    def n_symbols(self) -> int:
        """Size ``K`` of the per-cell observation alphabet."""
        return symbols.n_symbols(self.count_cap, self.confidence_bins)

    def to_dict(self) -> dict:
        """JSON-ready fields (tuples as lists), as ``model.json`` stores them."""
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict) -> "FoveaOptions":
        """The options of :meth:`to_dict`; a missing field takes the dataclass default.

        Raises
        ------
        ValueError
            For a field this class does not have.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown fovea option(s) {unknown}; known: {sorted(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


REDUCTIONS = (1, 2, 4, 8)
"""JPEG DCT-domain reductions libjpeg can decode at (OpenCV's ``IMREAD_REDUCED_*``)."""


@dataclass(frozen=True)
class FoveaPlan:
    """The fovea laid over one image size.

    Attributes
    ----------
    grid : Grid
    scales : tuple of int
        The scales in use, largest first (the size rule applied).
    sizes : tuple of (w, h)
        Per scale, the size its patches are rendered at for the detector.
    shrink : tuple of float
        Per scale, image pixels per rendered pixel (>= 1: patches are never upsampled
        under the bounded rule).
    max_face : tuple of int
        Per scale, the largest box side (pixels of the rendered patch) to detect; 0 = no limit.
    """

    grid: Grid
    scales: tuple[int, ...]
    sizes: tuple[tuple[int, int], ...]
    shrink: tuple[float, ...]
    max_face: tuple[int, ...]

    @property
    def common_size(self) -> tuple[int, int]:
        """The rendered size of the finest patch (under the paper's rule, of every patch)."""
        return self.sizes[-1]

    @property
    def reduction(self) -> int:
        """The coarsest JPEG reduction (of :data:`REDUCTIONS`) that still gives every patch
        at least its rendered resolution: decoding at 1/reduction loses nothing the eye uses."""
        finest = min(self.shrink)
        return max(k for k in REDUCTIONS if k <= finest + 1e-9)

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
        return tuple(Patch(self.patch_rect(s, col, row), s, sz) for s, sz in zip(self.scales, self.sizes))

    @property
    def n_distinct_patches(self) -> int:
        """How many distinct patches all fixations of an image use."""
        return sum((self.grid.n - s + 1) ** 2 for s in self.scales)


def plan_fovea(width: int, height: int, options: FoveaOptions, n: int, window: tuple[int, int] | None) -> FoveaPlan:
    """Lay the fovea over one image size: which scales, rendered at which sizes.

    The paper's rule (Section V-E, ``options.max_patch is None``): the common size is the
    pixel size of the smallest patch; while that is under ``options.min_patch`` (long,
    short -- matched to the image's orientation) the smallest scale is dropped and the
    common size grows to the next scale's.

    The bounded rule (``options.max_patch`` set): a patch of ``p`` image pixels is shrunk by
    ``f = max(min_face_px / window, p_w / cap_w, p_h / cap_h, 1)``, so it is never rendered
    larger than the cap nor finer than a ``min_face_px`` face needs; the smallest face it
    can show is ``window * f``. Scales are kept coarsest first up to the first whose
    smallest face is ``<= min_face_px``, and a scale whose rendering would be smaller than
    the detector's window is dropped. With ``options.input_multiple`` > 1 each kept
    scale's shrink is then aligned to the detector's padded input (:func:`aligned_shrink`).

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    options : FoveaOptions
    n : int
        Grid side.
    window : (w, h) or None
        The detector's smallest box, for ``restrict_sizes`` and the bounded rule (``None``:
        no size limits; the bounded rule then assumes a :data:`DEFAULT_WINDOW` px window).
    """
    scales = [s for s in options.scales if s <= n] or [n]
    if options.max_patch is None:
        scales, sizes, shrink = _paper_rule(width, height, n, scales, options)
    else:
        scales, sizes, shrink = _bounded_rule(width, height, n, scales, options, window)
    max_face = [0] * len(scales)
    if options.restrict_sizes and window is not None:
        win = max(window)
        for i in range(1, len(scales)):
            # a face larger than win * shrink[i-1] (image px) is already seen by the
            # coarser patch; in this patch's pixels that is win * shrink[i-1] / shrink[i]
            max_face[i] = int(np.ceil(win * shrink[i - 1] / shrink[i] * options.size_overlap))
    return FoveaPlan(Grid(width, height, n), tuple(scales), tuple(sizes), tuple(shrink), tuple(max_face))


Scales = tuple[list[int], list[tuple[int, int]], list[float]]
"""The kept scales (cells), each one's rendered size (w, h) and its shrink factor."""


def _patch_size(width: int, height: int, n: int, s: int) -> tuple[int, int]:
    """Pixels of an ``s``-cell patch of a ``width x height`` image on an ``n``-cell grid."""
    return max(1, round(width * s / n)), max(1, round(height * s / n))


def _oriented(pair: tuple[int, int], landscape: bool) -> tuple[int, int]:
    """``(long, short)`` as ``(w, h)`` for the image's orientation."""
    long_px, short_px = pair
    return (long_px, short_px) if landscape else (short_px, long_px)


def _paper_rule(width: int, height: int, n: int, scales: list[int], options: FoveaOptions) -> Scales:
    """Section V-E: drop the finest scales while their patch is under ``min_patch``; every
    patch is rendered at the smallest kept patch's size."""
    need_w, need_h = _oriented(options.min_patch, width >= height)
    scales = list(scales)
    while len(scales) > 1:
        w, h = _patch_size(width, height, n, scales[-1])
        if w >= need_w and h >= need_h:
            break
        scales.pop()
    common = _patch_size(width, height, n, scales[-1])
    shrink = [_patch_size(width, height, n, s)[0] / common[0] for s in scales]
    return scales, [common] * len(scales), shrink


def _bounded_rule(
    width: int, height: int, n: int, scales: list[int], options: FoveaOptions, window: tuple[int, int] | None
) -> Scales:
    """Bounded glimpses: each patch at most ``max_patch`` and no finer than a
    ``min_face_px`` face needs, coarsest first until one resolves ``min_face_px``."""
    win = max(window) if window is not None else DEFAULT_WINDOW
    cap_w, cap_h = _oriented(options.max_patch, width >= height)
    base = max(1.0, options.min_face_px / win)
    kept: list[int] = []
    sizes: list[tuple[int, int]] = []
    shrink: list[float] = []
    for s in scales:
        pw, ph = _patch_size(width, height, n, s)
        f = max(base, pw / cap_w, ph / cap_h)
        rw, rh = max(1, round(pw / f)), max(1, round(ph / f))
        if kept and min(rw, rh) < win:
            break
        kept.append(s)
        stop = win * f <= options.min_face_px * (1 + 1e-9)
        if options.input_multiple > 1:
            f, (rw, rh) = aligned_shrink(pw, ph, f, options.input_multiple, options.align_tolerance, win)
        sizes.append((rw, rh))
        shrink.append(f)
        if stop:
            break
    return kept, sizes, shrink


def padded(size: int, multiple: int) -> int:
    """``size`` rounded up to a multiple of ``multiple``."""
    return -(-size // multiple) * multiple


def aligned_shrink(pw: int, ph: int, f: float, multiple: int, tolerance: float = 0.0,
                   min_side: int = 1) -> tuple[float, tuple[int, int]]:
    """The shrink of a ``pw x ph`` patch planned at ``f``, for a detector that pads its input
    to multiples of ``multiple`` pixels.

    Among the shrinks in ``[1, f * (1 + tolerance)]`` whose rendering keeps both sides at
    least ``min_side`` (the detector's window), take those whose rendering has the
    smallest padded area, and of them the finest. With ``tolerance`` 0 that is the finest
    shrink whose rendering fits the padded size of ``f``'s: the same detector cost, more
    resolution.

    Returns
    -------
    shrink : float
    size : (w, h)
        The rendering, ``floor(p / shrink)`` per side (so that it never crosses into a
        larger padded size by rounding).
    """
    rw, rh = max(1, math.floor(pw / f + 1e-9)), max(1, math.floor(ph / f + 1e-9))
    candidates = {f}
    for side, rendered in ((pw, rw), (ph, rh)):
        candidates.update(side / (k * multiple) for k in range(1, padded(rendered, multiple) // multiple + 1))
    best: tuple[tuple[int, float], float, tuple[int, int]] | None = None
    for g in candidates:
        if g < 1.0 - 1e-12 or g > f * (1.0 + tolerance) + 1e-12:
            continue
        w, h = max(1, math.floor(pw / g + 1e-9)), max(1, math.floor(ph / g + 1e-9))
        if min(w, h) < min_side and g != f:
            continue
        key = (padded(w, multiple) * padded(h, multiple), g)
        if best is None or key < best[0]:
            best = (key, g, (w, h))
    assert best is not None  # f itself is always a candidate
    return best[1], best[2]
