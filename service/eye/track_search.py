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

from .cut_test import CUT_THRESHOLD
from .detectors import Detector
from .dynamics import Dynamics, PriorBelief, box_prior, cell_prior
from .fovea import FoveaPlan
from .grid import Grid, Rect
from .images import ReducedImage
from .local_look import local_model, local_plan
from .model import EyeModel
from .results import SearchOptions, SearchResult
from .search import search


@dataclass(frozen=True)
class TrackerOptions:
    """How a :class:`FaceTracker` follows faces.

    Parameters
    ----------
    dynamics : Dynamics
        The transition model between frames.
    cut_threshold : float
        A frame whose :func:`~service.eye.cut_test.cut_score` against the last frame seen exceeds this is a scene
        cut (the belief is reset to the model's prior). Fitted to the 16 training clips'
        labelled cuts by ``select-dynamics`` (docs/results/track_dynamics_cnn_cuts.json:
        no error in 944 transitions); the service's tracker uses it. Before the sixth
        session the test was the mean absolute difference of 32x18 thumbnails at 26.9,
        which missed 6 of those 32 cuts.
    window_faces : float
        A tracking look's window is this many face sides (of the largest followed face,
        counted in the grid's shorter cell side)...
    min_window : int
        ... but at least this many cells (odd).
    look_face_px : float
        A tracking look renders the followed face at about this side in pixels (at least
        the model's own resolution): a large face is looked at coarsely (bounded glimpses
        only, see :func:`~service.eye.local_look.local_plan`).
        The window and the size were chosen on the training clips (docs/tracking.md): 2
        face sides and 5 cells cost half the detector time of 3 and 7 at the same hit rate;
        a face rendered at 24 px lost faces (hit rate 0.864 -> 0.836); with finer looks and
        the full-scan fallback, 40 px lost fewer faces than 32 px (11 re-acquisitions of
        360 frames instead of 23) at a lower mean cost.
    finer_looks : bool
        Let a tracking look render a small face at ``look_face_px`` too, finer than the
        model's own resolution (:func:`~service.eye.local_look.local_plan`'s ``finer``);
        ``False``: never finer than the model (a 40 px face at 720p is seen at 17 px), and
        a small face a full scan found is lost by the next look.
    min_probability : float
        A face the tracking looks report is kept only if its posterior reaches this (a
        face the belief merely predicts, with no detection to back it, is not); otherwise
        the face counts as lost and the whole frame is searched.
    look : SearchOptions
        The tracking search (its stop rules; ``max_faces`` is taken from ``max_faces``).
    wide : SearchOptions
        The whole-frame search of acquisition and re-acquisition.
    scan_gap : int
        With ``wide.fallback="full"``: after a full scan that found no face (none kept by
        ``scan_min_probability``), the next ones in the same scene (until a cut) wait until
        more than this many frames have passed (the whole-frame search runs without its
        fallback meanwhile): a face-free view is not scanned whole on every frame.
        0: a scan whenever the eye finds no face. 5 and 0.5 below: chosen on the training
        clips (docs/tracking.md).
    scan_min_probability : float
        A full scan's face is kept only if its probability reaches this. That probability is
        the full scan's (:func:`~service.eye.baseline.full_scan`): the share of all the
        scan's box scores that falls in the face's cell, not the face box's own score. A lone
        stray box therefore gets 1.0, and a real face among several weak strays less than
        0.5 (seventh session: a 0.91 box among five of 0.21-0.32 got 0.425 and was dropped,
        on a test clip, docs/tracking.md; such a face is now kept by ``scan_min_score``). The
        value was chosen with this meaning on the training clips; each face kept that is not
        one costs a tracking look that loses it and another scan.
    scan_min_score : float
        With a model whose observation alphabet bins detector scores (``confidence_bins``:
        the CNN's), a full scan's face whose best box scores at least this is kept whatever
        its share (``scan_min_probability``): a real face among weak strays. 0: the share
        alone decides (always, for the cascade, whose boxes all score 1). 0.5 (the share's
        own threshold, not tuned): chosen on 26 training clips in the seventh session
        (docs/tracking.md, "A scan's face kept by its box's score"): hit rate 0.970 -> 0.977,
        cuts within 3 frames 51 -> 52 of 52, at 0.94x the mean time.
    sweep_every : int
        While no face is followed in a scene (not on its first frame), the whole-frame
        search runs on every this-many-th frame only; on the frames between, one *sweep*
        look of ``sweep_window`` cells at the most probable cell of the last failed
        search's belief, carried through the dynamics (the toolbox's one fixation per frame,
        applied to the area: an acquisition at 720p is a single glimpse of the whole frame).
        1: the whole-frame search on every such frame. 5 and 9 cells: chosen on the training
        clips (docs/tracking.md; every 8th frame re-acquired later).
    sweep_window : int
        The sweep look's window, cells (odd).
    sweep_face_px : float
        0: the sweep looks at the model's resolution (it then sees no face the failed
        whole-frame search could not). > 0: it renders a face of this side (pixels of the
        full frame) at about ``look_face_px``, as a tracking look renders a followed face, so
        that a face too small for the model's glimpse can be found by the sweeps; each failed
        look lowers the belief on its window, so the next one goes elsewhere (a tiling in
        the belief's order).
    sweep_fixations : int
        Fixations of a sweep at most (up to the tracking look's ``max_fixations``): each
        finer one costs about a whole-frame glimpse.
    sweep_min_probability : float
        A face a sweep finds is kept only if its posterior reaches this (and
        ``min_probability``): a finer sweep renders texture the model's tables were not
        fitted on, and its false faces score lower than its true ones.
    wide_from_lost : bool
        While no face is followed, the periodic whole-frame search starts from the carried
        belief of the failed searches (eq. 20's prediction) instead of the model's prior, so
        the sweeps after it go on where the last ones left off; a cut still starts afresh.

        The sweep settings were chosen on 16 training clips in four rounds (docs/tracking.md,
        "Finer sweeps"): finer sweeps at 60 px find faces too small for a 720p glimpse; their
        faces are kept at 0.98 (false positives on face-free frames 14 -> 3 %); one fixation,
        so that a sweep costs no more than the glimpse it stands in for (the WebSocket's frame
        budget), and the whole-frame searches between sweeps carry the belief, without which
        one-fixation sweeps restart their tiling every 5th frame (hit rate 0.938 -> 0.960 at
        1.06x the mean time of the model-resolution sweeps before). Two fixations found
        more (0.973) at about one glimpse more per swept frame.
    scan_new_scene : bool
        On a new scene (the first frame, or a cut) whose whole-frame search finds no face,
        scan the whole frame with the detector (as ``wide.fallback="full"`` does on every
        failed whole-frame search), keeping the faces that reach ``scan_min_probability``:
        faces too small for the model's glimpse are then found on the cut frame, not by the
        sweeps frames later. Needs full-resolution frames. Chosen on the 16 training clips in
        the sixth session (docs/tracking.md, "A new scene scanned whole"): cuts re-acquired
        within 3 frames 30/32 -> 32/32, hit rate 0.960 -> 0.972, at 1.01x the mean time.
    discover_every : int
        With ``max_faces`` > 1: a tracked frame whose looks report fewer faces than
        ``max_faces`` also runs the whole-frame search (without the full-scan fallback) when
        at least this many frames have passed since the last one, and adds the faces it
        finds away from the followed ones (:meth:`FaceTracker._discover`). 5: the sweep's
        period, fixed before the grouped training clips were run (docs/tracking.md). 0: never.
    max_faces : int
        Faces to follow at most.
    max_missed : int
        Frames a lost track keeps its identity (:class:`~service.eye.tracks.TrackBook`).
    """

    dynamics: Dynamics = Dynamics()
    cut_threshold: float = CUT_THRESHOLD
    window_faces: float = 2.0
    min_window: int = 5
    look_face_px: float = 40.0
    finer_looks: bool = True
    min_probability: float = 0.5
    look: SearchOptions = SearchOptions(max_fixations=2, confidence=0.9, trace=False)
    wide: SearchOptions = SearchOptions(trace=False)
    scan_gap: int = 5
    scan_min_probability: float = 0.5
    scan_min_score: float = 0.5
    sweep_every: int = 5
    sweep_window: int = 9
    sweep_face_px: float = 60.0
    sweep_fixations: int = 1
    sweep_min_probability: float = 0.98
    wide_from_lost: bool = True
    scan_new_scene: bool = True
    discover_every: int = 5
    max_faces: int = 1
    max_missed: int = 2

    def __post_init__(self) -> None:
        checks = (
            (("cut_threshold", "window_faces", "look_face_px"), lambda v: v > 0, "> 0"),
            (("max_faces", "sweep_every", "sweep_fixations"), lambda v: v >= 1, ">= 1"),
            (("sweep_face_px", "discover_every", "scan_gap"), lambda v: v >= 0, ">= 0"),
            (("min_probability", "scan_min_probability", "sweep_min_probability", "scan_min_score"), lambda v: 0 <= v <= 1,
             "in [0, 1]"),
            (("min_window", "sweep_window"), lambda v: v >= 1 and v % 2 == 1, "an odd number of cells"),
        )
        for names, ok, rule in checks:
            for name in names:
                if not ok(getattr(self, name)):
                    raise ValueError(f"{name} must be {rule}")


MODEL_SWEEPS = {"sweep_face_px": 0.0, "sweep_fixations": 2, "sweep_min_probability": 0.5, "wide_from_lost": False}
"""The :class:`TrackerOptions` fields of the sweeps before the fifth session: at the model's
resolution, two looks per swept frame, the whole-frame searches between them from the
prior. They find fewer of the faces the glimpse misses (hit rate 0.938 against the
default's 0.960 on the training clips) but cost about 13 ms per swept frame at 720p against
the default's 40-50 ms, which a 30 frames/s stream cannot wait for while no face is
followed: the WebSocket's default (``track_sweeps``, docs/tracking.md, "Finer sweeps")."""


STREAM_OPTIONS = {**MODEL_SWEEPS, "scan_new_scene": False}
"""The :class:`TrackerOptions` fields ``/v1/track`` replaces by default (``track_sweeps="model"``)
for a 30 frames/s stream: :data:`MODEL_SWEEPS`, and no full scan of a new scene (a 720p scan
is 150-200 ms, five or six frame intervals, and the tracker then needs every frame decoded
in full)."""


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

    def face_px(self, grid: Grid) -> float:
        """The hinted face's side (px): the box's longer side, or a cell's (of ``grid``)."""
        if self.box is not None:
            return float(max(self.box.w, self.box.h))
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
    face_px = hint.face_px(grid)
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
