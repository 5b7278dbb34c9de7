"""The searches of tracking: a look near a known face, and the whole-frame search.

:class:`TrackSearch` runs both for one model, caching the tracking looks' plans
(:mod:`service.eye.local_look`) per frame size, window and resolution.
:func:`search_from_hint` is the stateless form: one image and a hint from a previous answer
(a box or a cell), turned by the dynamics (:mod:`service.eye.dynamics`) into the initial
belief of a tracking look, with the whole-frame search when the look loses the face.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .baseline import full_scan
from .detectors import Detector
from .dynamics import PriorBelief, box_prior, cell_prior
from .fovea import FoveaPlan
from .grid import Grid, Rect
from .images import ReducedImage
from .local_look import local_model, local_plan
from .model import EyeModel
from .results import SearchOptions, SearchResult
from .search import search
from .tracker_options import TrackerOptions


class TrackSearch:
    """The two searches of tracking for one model (plans cached; no per-video state).

    Parameters
    ----------
    model : EyeModel
    options : TrackerOptions
    """

    def __init__(self, model: EyeModel, options: TrackerOptions = TrackerOptions()) -> None:
        self.model, self.options = model, options
        self._plans: dict[tuple, FoveaPlan] = {}
        self._local_plans: dict[tuple, tuple[FoveaPlan, EyeModel]] = {}

    def kept(self, result: SearchResult, minimum: float = 0.0) -> bool:
        """Whether a tracking look's answer stands: a face whose posterior reaches
        ``min_probability`` and ``minimum`` (else the face counts as lost)."""
        return bool(result.faces) and result.map_probability >= max(self.options.min_probability, minimum)

    def scan_kept(self, result: SearchResult, keeps_eye: bool = False) -> SearchResult:
        """A full scan's answer with only the faces whose share reaches ``scan_min_probability``
        or, for a model that bins detector scores, whose best box reaches ``scan_min_score``;
        with ``keeps_eye``, the eye's own faces (:attr:`SearchResult.eye_faces`) if none is kept."""
        o = self.options
        by_score = o.scan_min_score > 0 and bool(self.model.fovea.confidence_bins)
        keep = tuple(f for f in result.faces
                     if f.probability >= o.scan_min_probability or (by_score and f.score >= o.scan_min_score))
        if not keep and keeps_eye:
            keep = result.eye_faces
        return result if keep == result.faces else dataclasses.replace(result, faces=keep)

    def scan_stands(self, result: SearchResult) -> bool:
        """Whether a reduced scan's answer stands without the scan of every pixel
        (``rescan_full``): it keeps a face (:meth:`scan_kept`) and, for a model that bins
        detector scores, its first face's best box reaches ``rescan_min_score``."""
        kept = self.scan_kept(result).faces
        scored = bool(self.model.fovea.confidence_bins)
        return bool(kept) and (not scored or kept[0].score >= self.options.rescan_min_score)

    def scan_answer(self, result: SearchResult, gray: np.ndarray, detector: Detector,
                    keeps_eye: bool = False) -> SearchResult:
        """A whole-frame scan's answer as the tracker keeps it: with ``rescan_full`` and a
        reduced scan (``scan_scale`` < 1) whose answer does not stand (:meth:`scan_stands`),
        the scan of every pixel of ``gray`` first (:meth:`rescanned`); then the faces
        :meth:`scan_kept` keeps."""
        o = self.options
        if o.rescan_full and o.scan_scale < 1 and not self.scan_stands(result):
            result = self.rescanned(result, gray, detector)
        return self.scan_kept(result, keeps_eye)

    def rescanned(self, result: SearchResult, gray: np.ndarray, detector: Detector) -> SearchResult:
        """A reduced whole-frame scan's answer (``scan_scale`` < 1) replaced by the scan of
        every pixel of ``gray`` (``(H, W)`` uint8, the frame): what the scan saw, the eye's
        fixations and faces of ``result`` kept, both scans' pixels and time counted
        (``rescan_full``)."""
        full = full_scan(gray, self.model, detector, max_faces=self.options.max_faces)
        return dataclasses.replace(result, faces=full.faces, map_cell=full.map_cell,
                                   map_probability=full.map_probability,
                                   no_face_probability=full.no_face_probability,
                                   search_ms=result.search_ms + full.search_ms,
                                   detector_pixels=result.detector_pixels + full.detector_pixels)

    def _carried(self, face: np.ndarray, no_face: float) -> PriorBelief:
        """A belief carried from earlier frames (face mass per cell ``(n, n)``, "no face"),
        its later rounds of ``max_faces`` judged against the model's own no-face prior
        (:class:`~service.eye.dynamics.PriorBelief`)."""
        return PriorBelief(face, min(no_face, 1.0 - 1e-9), self.model.no_face_prior)

    def wide(self, image: np.ndarray | ReducedImage, detector: Detector, options: SearchOptions,
             results: list[SearchResult], plan: FoveaPlan | None = None,
             start: tuple[np.ndarray, float] | None = None) -> PriorBelief:
        """The model's whole-frame search from its prior, or from ``start`` (face mass per
        cell ``(n, n)`` and "no face", a carried belief); appends its result, returns its belief."""
        w, h = _size(image)
        n = self.model.grid_size
        if start is None:
            prior = self.model.no_face_prior if options.no_face_prior is None else options.no_face_prior
            belief = PriorBelief(np.ones((n, n)), prior)
        else:
            belief = self._carried(*start)
        if plan is None:
            plan = self._plan(w, h, detector)
        results.append(search(image, self.model, detector, options, plan, belief))
        return belief

    def local(self, image: np.ndarray | ReducedImage, detector: Detector, options: SearchOptions, face: np.ndarray,
              no_face: float, face_px: float, results: list[SearchResult]) -> PriorBelief:
        """Tracking looks from a predicted belief (eq. 20) near a face of side ``face_px``
        (a later face of ``max_faces`` against the model's own no-face prior, see
        :class:`~service.eye.dynamics.PriorBelief`)."""
        belief = self._carried(face, no_face)
        plan, model = self._look_near(*_size(image), face_px, detector)
        results.append(search(image, model, detector, options, plan, belief))
        return belief

    def sweep(self, image: np.ndarray | ReducedImage, detector: Detector, options: SearchOptions, face: np.ndarray,
              no_face: float, results: list[SearchResult]) -> PriorBelief:
        """One look of ``sweep_window`` cells from a carried belief (at the model's resolution,
        or finer with ``sweep_face_px``)."""
        belief = self._carried(face, no_face)
        plan, model = self._sweep_look(*_size(image), detector)
        options = dataclasses.replace(options, max_fixations=min(options.max_fixations, self.options.sweep_fixations))
        results.append(search(image, model, detector, options, plan, belief))
        return belief

    def reduction(self, width: int, height: int, detector: Detector, face_px: float | None = None,
                  sweep: bool = False) -> int:
        """The coarsest JPEG reduction (1, 2, 4 or 8) of a ``width x height`` frame that loses
        nothing any search of the next step may render: the whole-frame search's, a tracking
        look's near a face of side ``face_px`` (if one is followed) and a sweep look's (if
        ``sweep``). The minimum of their plans' :attr:`~service.eye.fovea.FoveaPlan.reduction`:
        a look that renders a small face finer than the model's glimpses needs full resolution.

        Raises
        ------
        ValueError
            If no plan fits the frame (e.g. smaller than the grid).
        """
        plans = [self._plan(width, height, detector)]
        if face_px:
            plans.append(self._look_near(width, height, face_px, detector)[0])
        if sweep:
            plans.append(self._sweep_look(width, height, detector)[0])
        return min(int(p.reduction) for p in plans)

    def _look_near(self, width: int, height: int, face_px: float, detector: Detector) -> tuple[FoveaPlan, EyeModel]:
        """The plan and windowed model of a tracking look near a face of side ``face_px``:
        a window of ``window_faces`` face sides (at least ``min_window`` cells), rendered so
        the face is about ``look_face_px``."""
        n = self.model.grid_size
        face_cells = face_px / min(width / n, height / n)
        window = max(self.options.min_window, int(np.ceil(self.options.window_faces * face_cells)) | 1)
        return self._local(width, height, window, self._resolve(face_px, detector), detector)

    def _sweep_look(self, width: int, height: int, detector: Detector) -> tuple[FoveaPlan, EyeModel]:
        """The plan and windowed model of a sweep look (``sweep_window`` cells)."""
        face_px = self.options.sweep_face_px
        return self._local(width, height, self.options.sweep_window, self._resolve(face_px, detector) if face_px else 0,
                           detector)

    def _resolve(self, face_px: float, detector: Detector) -> int:
        """The smallest face (px) a look must resolve so that a face of side ``face_px`` is
        rendered at about ``look_face_px``, in steps of sqrt(2) (few plans)."""
        resolve = max(detector.window) * face_px / self.options.look_face_px
        return int(2 ** (np.floor(2 * np.log2(max(resolve, 1.0))) / 2))

    def _plan(self, width: int, height: int, detector: Detector) -> FoveaPlan:
        key = (width, height, tuple(detector.window))
        if key not in self._plans:
            self._plans[key] = self.model.plan(width, height, detector.window)
        return self._plans[key]

    def _local(self, width: int, height: int, window: int, resolve: int, detector: Detector) -> tuple[FoveaPlan, EyeModel]:
        key = (width, height, window, resolve, tuple(detector.window))
        if key not in self._local_plans:
            plan = local_plan(self.model, width, height, window, detector.window, resolve or None,
                              self.options.finer_looks and resolve > 0)
            self._local_plans[key] = (plan, local_model(self.model, plan))
        return self._local_plans[key]


def _size(image: np.ndarray | ReducedImage) -> tuple[int, int]:
    """Full-resolution ``(width, height)``."""
    if isinstance(image, ReducedImage):
        return image.width, image.height
    return image.shape[1], image.shape[0]


@dataclass(frozen=True)
class FaceHint:
    """Where a face was in the previous frame (from a previous answer): its box, or its cell."""

    box: Rect | None = None
    cell: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if (self.box is None) == (self.cell is None):
            raise ValueError("a face hint is a box or a cell (exactly one)")
        if self.box is not None and (self.box.w <= 0 or self.box.h <= 0):
            raise ValueError("the hint's box must have a positive size")

    def face_px(self, grid: Grid, options: TrackerOptions) -> float:
        """The hinted face's side (px): its box's, as ``options`` size a followed face
        (:meth:`TrackerOptions.face_px`), or a cell's longer side (of ``grid``)."""
        if self.box is not None:
            return options.face_px(self.box)
        r = grid.cell_rect(*self.cell)
        return float(max(r.w, r.h))


def search_from_hint(image: np.ndarray | ReducedImage, searches: TrackSearch, detector: Detector,
                     options: SearchOptions, hint: FaceHint, plan: FoveaPlan | None = None) -> SearchResult:
    """One image searched from a hint: the hinted face pushed through the dynamics, a
    tracking look, and the whole-frame search if the look loses it.

    Returns
    -------
    SearchResult
        The last search's, with the fixations, detector pixels and time of both searches.

    Raises
    ------
    ValueError
        For a cell outside the grid or a box outside the image.
    """
    t0 = time.perf_counter()
    w, h = _size(image)
    model = searches.model
    grid = Grid(w, h, model.grid_size)
    if hint.box is not None:
        b = hint.box
        if b.x + b.w <= 0 or b.y + b.h <= 0 or b.x >= w or b.y >= h:
            raise ValueError(f"prior_box {b.x},{b.y},{b.w},{b.h} is outside the {w}x{h} image")
        face, no_face = box_prior(grid, b)
    else:
        face, no_face = cell_prior(grid.n, hint.cell)
    face_px = hint.face_px(grid, searches.options)
    face, no_face = searches.options.dynamics.predict(face, no_face)
    look = dataclasses.replace(searches.options.look, max_faces=options.max_faces, seed=options.seed)
    results: list[SearchResult] = []
    searches.local(image, detector, look, face, no_face, face_px, results)
    if not searches.kept(results[-1]):
        searches.wide(image, detector, options, results, plan)
    last = results[-1]
    return dataclasses.replace(
        last,
        fixations=tuple(f for r in results for f in r.fixations),
        n_fixations=sum(r.n_fixations for r in results),
        detector_pixels=sum(r.detector_pixels for r in results),
        search_ms=(time.perf_counter() - t0) * 1000.0,
    )
