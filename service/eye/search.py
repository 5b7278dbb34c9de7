"""MI-POMDP search (Section V-F): fixate, detect in the fovea, update the belief, repeat.

One call = one image = one :class:`~service.eye.fovea.FovealView`; nothing is shared
between calls but the (read-only) model and the caller's detector.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .belief import Belief
from .detectors import Detector, check_gray, check_size
from .faces import estimate_box, face_mask
from .fovea import FoveaPlan
from .foveal_view import FovealView
from .images import ReducedImage
from .model import EyeModel
from .policies import make_policy
from .results import Face, Fixation, SearchOptions, SearchResult

NO_FACE_WINS = 0.5
"""A round ends with "no face" once its posterior reaches this (the MAP decision between
"no face" and the most probable face cell, when they are the only contenders)."""


def search(
    gray: np.ndarray | ReducedImage,
    model: EyeModel,
    detector: Detector,
    options: SearchOptions = SearchOptions(),
    plan: FoveaPlan | None = None,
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

    Returns
    -------
    SearchResult
        ``method="mipomdp"``; ``map_cell`` and ``no_face_probability`` describe the first
        face searched for, ``faces`` every face that beat "no face".
    """
    t0 = time.perf_counter()
    if isinstance(gray, ReducedImage):
        image = gray
        check_gray(image.pixels)
        if image.reduction > 1 and options.fallback == "full":
            raise ValueError("fallback='full' needs the full-resolution image, not a reduced decode")
        check_size(image.width, image.height, min_side=model.grid_size)
        gray = image.pixels
    else:
        gray = check_gray(gray, min_side=model.grid_size)
        image = ReducedImage.full(gray)
    w, h = image.width, image.height
    if plan is None:
        plan = model.plan(w, h, detector.window)
    view = FovealView(image, plan, detector, model.fovea.count_cap, model.fovea.confidence_bins)
    rng = np.random.default_rng(options.seed)
    policy = make_policy(options.policy, model.kernel, options.sample)
    prior = model.no_face_prior if options.no_face_prior is None else options.no_face_prior
    belief = Belief(model.grid_size, prior)
    deadline = None if options.deadline_ms is None else t0 + options.deadline_ms / 1000.0

    trace: list[Fixation] = []
    faces: list[Face] = []
    n_fix = 0
    first: tuple[tuple[int, int], float, float] | None = None
    out_of_time = False
    for _face_round in range(options.max_faces):
        visited: set[tuple[int, int]] = set()
        seen = np.zeros((model.grid_size, model.grid_size), bool)
        for _ in range(options.max_fixations):
            cell = policy.choose(belief.face_distribution(), rng, seen if options.inhibit_return else None)
            if options.stop_on_repeat and cell in visited:
                break
            visited.add(cell)
            seen[cell[1], cell[0]] = True
            counts, looks = view.look(*cell)
            belief.update(model.observation.log_likelihood_ratio(cell, counts))
            n_fix += 1
            top = belief.max_probability()
            now = time.perf_counter()
            if options.trace:
                trace.append(
                    Fixation(
                        index=n_fix - 1,
                        cell=cell,
                        center=plan.grid.cell_center(*cell),
                        patches=tuple(lk.patch for lk in looks),
                        detections=int(sum(len(lk.boxes) for lk in looks)),
                        max_probability=top,
                        entropy=belief.entropy(),
                        ms=(now - t0) * 1000.0,
                    )
                )
            if options.confidence is not None and top >= options.confidence:
                break
            if deadline is not None and now >= deadline:
                out_of_time = True
                break
        cell = belief.map_cell()
        p_face = float(belief.face_probabilities()[cell[1], cell[0]])
        p_none = belief.no_face_probability
        if first is None:
            first = (cell, p_face, p_none)
        if p_none >= NO_FACE_WINS:
            break
        box = estimate_box(view.boxes(), plan.grid, cell)
        if options.refine:
            closer = view.look_closer(box, model.fovea.max_patch)
            if closer is not None:
                box = closer[0]
                cell = plan.grid.cell_of(box.x + box.w / 2.0, box.y + box.h / 2.0)
                if len(faces) == 0:
                    first = (cell, first[1], first[2])
        faces.append(Face(box, plan.grid.cell_center(*cell), cell, p_face))
        if out_of_time or len(faces) >= options.max_faces:
            break
        belief.suppress(face_mask(plan.grid, box, cell))

    if first is None:  # pragma: no cover - the face loop runs at least once (max_faces >= 1)
        raise RuntimeError("search ended before its first round")
    if options.fallback == "full" and not faces:
        # the eye found nothing: look at everything before saying "no face"
        from .baseline import full_scan

        full = full_scan(gray, model, detector, max_faces=options.max_faces)
        return dataclasses.replace(
            full,
            method="mipomdp",
            fixations=tuple(trace),
            n_fixations=n_fix,
            entropy=belief.entropy(),
            search_ms=(time.perf_counter() - t0) * 1000.0,
            detector_pixels=view.detector_pixels + full.detector_pixels,
            fallback=True,
        )
    return SearchResult(
        method="mipomdp",
        image_size=(w, h),
        faces=tuple(faces),
        map_cell=first[0],
        map_probability=first[1],
        no_face_probability=first[2],
        entropy=belief.entropy(),
        fixations=tuple(trace),
        n_fixations=n_fix,
        search_ms=(time.perf_counter() - t0) * 1000.0,
        detector_pixels=view.detector_pixels,
    )
