"""MI-POMDP search (Section V-F): fixate, detect in the fovea, update the belief, repeat.

One call = one image = one :class:`~service.eye.fovea.FovealView`; nothing is shared
between calls but the (read-only) model and the caller's detector.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .belief import Belief
from .calibration import PLACE_RADIUS, Calibration
from .detectors import Detector
from .faces import estimate_box, face_mask
from .fovea import FoveaPlan
from .foveal_view import FovealView
from .images import ReducedImage
from .model import EyeModel
from .patch_observation import CellLedger
from .policies import make_policy
from .results import Face, Fixation, SearchOptions, SearchResult

NO_FACE_WINS = 0.5
"""A round ends with "no face" once its posterior reaches this (the MAP decision between
"no face" and the most probable face cell, when they are the only contenders)."""


# over 60 lines only by its numpydoc docstring (parameters, returns, raises): the code is under 40
def search(
    gray: np.ndarray | ReducedImage,
    model: EyeModel,
    detector: Detector,
    options: SearchOptions = SearchOptions(),
    plan: FoveaPlan | None = None,
    initial_belief: Belief | None = None,
) -> SearchResult:
    """Find faces with the digital eye.

    Parameters
    ----------
    gray : (H, W) uint8 or ReducedImage
        The image; both (full-resolution) sides must be >= the grid size. A
        :class:`~service.eye.images.ReducedImage` (decoded at a reduction, e.g. the plan's
        :attr:`~service.eye.fovea.FoveaPlan.reduction`) is searched in full-resolution
        coordinates; ``fallback="full"`` then needs the full-resolution image.
    model : EyeModel
    detector : Detector
        This thread's detector (built from ``model.detector`` or a variant of it).
    options : SearchOptions
    plan : FoveaPlan, optional
        ``model.plan(W, H, detector.window)`` if the caller has it already (the engine's
        :class:`~service.engine.backend.Backend` computes it once per image size).
    initial_belief : Belief, optional
        The belief before the first fixation (e.g. the last frame's posterior carried over
        by the dynamics of eq. 20, :mod:`service.eye.dynamics`); updated in place. ``None``:
        the model's prior (uniform over cells, ``no_face_prior`` on "no face").

    Returns
    -------
    SearchResult
        ``method="mipomdp"``; ``map_cell`` and ``no_face_probability`` describe the first
        face searched for, ``faces`` every face that beat "no face", most probable first
        (a later round's posterior is conditional on the earlier faces' cells being ruled
        out, so it can exceed an earlier face's).
    """
    t0 = time.perf_counter()
    image = _checked(gray, model, options)
    if plan is None:
        plan = model.plan(image.width, image.height, detector.window)
    run = _Search(image, model, detector, options, plan, t0, initial_belief)
    faces: list[Face] = []
    first: tuple[tuple[int, int], float, float, float] | None = None
    for face_round in range(1, options.max_faces + 1):
        out_of_time = run.fixate_until_stop()
        cell, p_cell, p_place, p_none = run.decision()
        if first is None:
            first = (cell, p_cell, p_place, p_none)
        if not run.reports_a_face(p_place, p_none, face_round):
            break
        face = run.face_at(cell, p_place, face_round)
        if not faces:  # refinement may move the first face's cell
            first = (face.cell, p_cell, p_place, p_none)
        faces.append(face)
        if out_of_time or len(faces) >= options.max_faces:
            break
        run.belief.suppress(face_mask(plan.grid, face.box, face.cell))
    if first is None:  # pragma: no cover - the face loop runs at least once (max_faces >= 1)
        raise RuntimeError("search ended before its first round")
    ranked = tuple(sorted(faces, key=lambda f: -f.probability))
    if options.fallback == "full" and (not faces or faces[0].score < options.fallback_score
                                       or faces[0].probability < options.fallback_probability):
        return run.fall_back_to_full_scan(ranked)
    return SearchResult(
        method="mipomdp",
        image_size=(image.width, image.height),
        faces=ranked,
        map_cell=first[0],
        map_probability=first[1],
        place_probability=first[2],
        no_face_probability=first[3],
        entropy=run.belief.entropy(),
        fixations=tuple(run.trace),
        n_fixations=run.n_fixations,
        search_ms=run.elapsed_ms(),
        detector_pixels=run.view.detector_pixels,
    )


def _checked(gray: np.ndarray | ReducedImage, model: EyeModel, options: SearchOptions) -> ReducedImage:
    """The image as a :class:`ReducedImage`, validated for a search with ``options``."""
    if isinstance(gray, ReducedImage) and gray.reduction > 1 and options.fallback == "full":
        raise ValueError("fallback='full' needs the full-resolution image, not a reduced decode")
    return ReducedImage.checked(gray, model.grid_size)


class _Search:
    """The state of one search: the foveal view, the belief, the policy and the trace."""

    def __init__(
        self, image: ReducedImage, model: EyeModel, detector: Detector, options: SearchOptions, plan: FoveaPlan, t0: float,
        initial_belief: Belief | None = None,
    ) -> None:
        self.image, self.model, self.detector, self.options, self.plan, self.t0 = image, model, detector, options, plan, t0
        self.view = FovealView(image, plan, detector, model.fovea.count_cap, model.fovea.confidence_bins)
        self.rng = np.random.default_rng(options.seed)
        self.policy = make_policy(options.policy, model.kernel, options.sample)
        prior = model.no_face_prior if options.no_face_prior is None else options.no_face_prior
        self.belief = Belief(model.grid_size, prior) if initial_belief is None else initial_belief
        self.deadline = None if options.deadline_ms is None else t0 + options.deadline_ms / 1000.0
        self.trace: list[Fixation] = []
        self.n_fixations = 0
        self.ledger = (
            CellLedger(model.observation.scales, model.grid_size) if model.observation.kind == "patch" else None
        )
        """The patch model's record of the (scale, cell) pairs read (each is evidence once);
        ``None`` for the paper's model, which counts every patch of every fixation."""

    def elapsed_ms(self) -> float:
        return (time.perf_counter() - self.t0) * 1000.0

    def fixate_until_stop(self) -> bool:
        """One round of fixations (eqs. 18-20 per fixation) until a stop rule fires: a
        fixation that would show no cell not yet seen at its scale (the patch model) or a
        repeated fixation (the paper's model), the confidence, the fixation cap or the deadline. Returns
        whether the deadline stopped it."""
        o, n = self.options, self.model.grid_size
        visited: set[tuple[int, int]] = set()
        seen = np.zeros((n, n), bool)
        for _ in range(o.max_fixations):
            cell = self.policy.choose(self.belief.face_distribution(), self.rng, seen if o.inhibit_return else None)
            if self.ledger is None:  # the paper's model
                if o.stop_on_repeat and cell in visited:
                    return False
            else:
                keys = self.view.keys(*cell)
                if not self.ledger.brings_news(keys):
                    return False  # nothing new to see: the belief cannot change
            visited.add(cell)
            seen[cell[1], cell[0]] = True
            counts, looks = self.view.look(*cell)
            fresh = []
            if self.ledger is not None:  # the paper's model reads only the fixation's summed symbols
                for key, lk in zip(keys, looks):
                    cells = self.ledger.take(key)
                    if cells.any():
                        fresh.append((key, self.view.patch_symbols(lk), cells))
            self.belief.update(self.model.observation.evidence(cell, counts, fresh))
            self.n_fixations += 1
            top = self.belief.max_probability()
            now = time.perf_counter()
            if o.trace:
                self._record(cell, looks, top, now)
            if o.confidence is not None and top >= o.confidence:
                return False
            if self.deadline is not None and now >= self.deadline:
                return True
        return False

    def _record(self, cell: tuple[int, int], looks: list, top: float, now: float) -> None:
        self.trace.append(
            Fixation(
                index=self.n_fixations - 1,
                cell=cell,
                center=self.plan.grid.cell_center(*cell),
                patches=tuple(lk.patch for lk in looks),
                detections=int(sum(len(lk.boxes) for lk in looks)),
                max_probability=top,
                entropy=self.belief.entropy(),
                ms=(now - self.t0) * 1000.0,
                belief=tuple(map(tuple, self.belief.face_probabilities().tolist())) if self.options.belief else (),
            )
        )

    def decision(self) -> tuple[tuple[int, int], float, float, float]:
        """The MAP face cell, its posterior, the raw probability of a face at that place
        (the belief's mass within :data:`~service.eye.calibration.PLACE_RADIUS` cells of
        it) and P(no face)."""
        cell = self.belief.map_cell()
        p_cell = float(self.belief.face_probabilities()[cell[1], cell[0]])
        return cell, p_cell, self.belief.mass_near(cell, PLACE_RADIUS), self.belief.no_face_probability

    def calibration_for(self, face_round: int) -> Calibration | None:
        """The model's calibration of the ``face_round``-th face: ``later_calibration`` for
        a later face when the model has one, else ``calibration``."""
        later = self.model.later_calibration
        return later if face_round > 1 and later is not None else self.model.calibration

    def reports_a_face(self, p_place: float, p_none: float, face_round: int = 1) -> bool:
        """Without a calibration, a face wins when "no face" falls below
        :data:`NO_FACE_WINS`; with one, when the calibrated probability reaches the model's
        ``face_decision`` (:data:`~service.eye.calibration.FACE_DECISION` unless chosen on
        face-free crops, :mod:`service.fit.decision`)."""
        cal = self.calibration_for(face_round)
        if cal is None:
            return p_none < NO_FACE_WINS
        return cal(p_place) >= self.model.face_decision

    def face_at(self, cell: tuple[int, int], p_place: float, face_round: int = 1) -> Face:
        """The ``face_round``-th face, at ``cell``: its box from the boxes seen, sharpened by
        one closer look with ``options.refine``."""
        grid = self.plan.grid
        box = estimate_box(self.view.boxes(), grid, cell)
        score = None
        if self.options.refine:
            closer = self.view.look_closer(box, self.model.fovea.max_patch)
            if closer is not None:
                box, score = closer
                cell = grid.cell_of(*box.center)
        cal = self.calibration_for(face_round)
        return Face(box, grid.cell_center(*cell), cell, p_place if cal is None else cal(p_place), p_place, face_round,
                    score=self.view.best_score(cell) if score is None else score)

    def fall_back_to_full_scan(self, eye_faces: tuple[Face, ...] = ()) -> SearchResult:
        """The eye found nothing (or only ``eye_faces``, weak ones): look at everything
        before answering; the scan's answer, with ``eye_faces`` recorded beside it."""
        from .baseline import full_scan

        full = full_scan(self.image.pixels, self.model, self.detector, max_faces=self.options.max_faces,
                         scale=self.options.fallback_scale)
        return dataclasses.replace(
            full,
            method="mipomdp",
            fixations=tuple(self.trace),
            n_fixations=self.n_fixations,
            entropy=self.belief.entropy(),
            search_ms=self.elapsed_ms(),
            detector_pixels=self.view.detector_pixels + full.detector_pixels,
            fallback=True,
            eye_faces=eye_faces,
        )
