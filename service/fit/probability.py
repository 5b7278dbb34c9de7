"""Fitting the probability calibration of a model and its folds on training images only.

A calibration (:mod:`service.eye.calibration`) maps a face's raw probability (the belief's
mass near the most probable cell, ``SearchResult.place_probability``) to the rate of hits.
It is fitted on pairs (raw probability, was the most probable cell a hit) of searches on
images the searching model was not fitted on, with each image's face-free crop (never a
hit), so that the probability is that of a real face at that place in images with and
without one. Two sources of pairs, both reading no image of the fold a model holds out:

- ``halves`` (needs the fit's per-image statistics, ``fit --stats``): each model's training
  images are split in two halves, each half's tables are rebuilt from the statistics, and
  each half's model searches a sample of the other half. Clean, and costly: the statistics
  of a fit take about an hour here.
- ``folds`` (cross-fitting, as scikit-learn's ``CalibratedClassifierCV`` does): every fold
  model searches the images it held out; fold k's calibration is fitted on the pairs of
  the *other* folds (images of its training folds), the full model's on all of them. No
  statistics are needed. The other folds' models were fitted with fold k's images among
  theirs, so fold k's calibration depends on them at second hand (not on its searches).

Two maps: Platt scaling (``platt``, scipy's maximum likelihood) and isotonic regression
(``isotonic``, scikit-learn's ``IsotonicRegression``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

from ..engine.backend import Backend, SearchRequest
from ..eye.calibration import Calibration, IsotonicCalibration, ProbabilityCalibration, log_odds
from ..eye.model import EyeModel
from ..eye.results import SearchOptions
from .composites import later_face_pairs
from .dataset import LabelledImage
from .evaluate import HIT_RADIUS, score, searchable_crop
from .fitting import EyeGeometry, StatsCache, build_model, fold_tables
from .folds import held_out_names, model_folders

FIT_EXTRA = "pip install 'digital-eye[fit]'"
"""How to install scipy and scikit-learn for :func:`fit_platt` and :func:`fit_isotonic`."""
PAIR_SOURCES = ("halves", "folds")
"""Where the calibration pairs come from (see the module docstring)."""
INNER_SEED = 7
"""Seed of the split of each fold's training images into two halves."""


def fit_platt(p: np.ndarray, hits: np.ndarray) -> ProbabilityCalibration:
    """Maximum-likelihood ``a, b`` of ``P(hit) = sigmoid(a logit(p) + b)``.

    Parameters
    ----------
    p : (m,) float
        Raw probabilities (``SearchResult.place_probability``).
    hits : (m,) bool
    """
    try:
        from scipy.optimize import minimize
    except ImportError as exc:
        raise ValueError(f"the calibration fit needs scipy, an optional extra: {FIT_EXTRA}") from exc

    z = log_odds(p)
    y = np.asarray(hits, float)

    def nll(w: np.ndarray) -> float:
        t = w[0] * z + w[1]
        return float(np.sum(np.logaddexp(0.0, t) - y * t))

    w = minimize(nll, np.array([1.0, 0.0]), method="BFGS").x
    return ProbabilityCalibration(float(w[0]), float(w[1]), int(len(y)))


def fit_isotonic(p: np.ndarray, hits: np.ndarray) -> IsotonicCalibration:
    """The non-decreasing map of ``p`` to the hit rate that fits best in squared error
    (scikit-learn's pool-adjacent-violators), kept as its knots.

    Parameters
    ----------
    p : (m,) float
        Raw probabilities.
    hits : (m,) bool
    """
    try:
        from sklearn.isotonic import IsotonicRegression
    except ImportError as exc:
        raise ValueError(f"the isotonic calibration needs scikit-learn, an optional extra: {FIT_EXTRA}") from exc

    iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip").fit(np.asarray(p, float), np.asarray(hits, float))
    return IsotonicCalibration(tuple(map(float, iso.X_thresholds_)), tuple(map(float, iso.y_thresholds_)), int(len(p)))


MAPS: dict[str, Callable[[np.ndarray, np.ndarray], Calibration]] = {"platt": fit_platt, "isotonic": fit_isotonic}
"""The calibration maps ``calibrate-probability --map`` can fit."""


def pair_of(backend: Backend, data: bytes | np.ndarray, item: LabelledImage | None, request: SearchRequest) -> tuple[float, bool]:
    """``(raw probability, hit)`` of one search: ``item`` labels the face (``None``: a
    face-free crop, never a hit)."""
    res = backend.answer(data, request).result
    if item is None:
        return res.place_probability, False
    return res.place_probability, score(res, item, backend.model.grid_size)[0] <= HIT_RADIUS


def image_pairs(backend: Backend, item: LabelledImage, request: SearchRequest) -> list[tuple[float, bool]]:
    """The pairs of one labelled image and of its face-free crop (if it has one)."""
    out = [pair_of(backend, item.path.read_bytes(), item, request)]
    crop = searchable_crop(item, backend.model.grid_size)
    if crop is not None:
        out.append(pair_of(backend, crop, None, request))
    return out


def first_face_pairs(backend: Backend, sample: list[LabelledImage], request: SearchRequest,
                     progress: bool = True) -> list[tuple[float, bool]]:
    """The pairs of the most probable face of each image in ``sample`` and of its crop."""
    out = []
    for it in tqdm(sample, desc="calibration searches", unit="img", disable=not progress):
        out += image_pairs(backend, it, request)
    return out


PairSource = Callable[[Backend, list[LabelledImage], SearchRequest, bool], list[tuple[float, bool]]]
"""How one half's model turns a sample of the other half into pairs."""


def calibration_pairs(
    items: list[LabelledImage],
    model_for_half: Callable[[np.ndarray], EyeModel],
    train: np.ndarray,
    per_fold: int,
    options: SearchOptions,
    progress: bool = True,
    source: PairSource = first_face_pairs,
) -> tuple[np.ndarray, np.ndarray]:
    """(raw probability, hit) of up to ``per_fold`` training images, each searched by the model
    of the other half of ``train`` (indices into ``items``): by default each image's most
    probable face and that of its face-free crop (:func:`~service.fit.evaluate.face_free_crop`,
    never a hit), so that the calibrated probability is that of a real face at that place,
    in images with and without one; ``source`` may make other pairs of the same images
    (:func:`~service.fit.composites.later_face_pairs`)."""
    rng = np.random.default_rng(INNER_SEED)
    order = rng.permutation(train)
    halves = (order[: len(order) // 2], order[len(order) // 2 :])
    request = SearchRequest(options=dataclasses.replace(options, trace=False))
    pairs: list[tuple[float, bool]] = []
    for k in (0, 1):
        backend = Backend(model_for_half(halves[1 - k]))
        pairs += source(backend, [items[int(i)] for i in halves[k][: per_fold // 2]], request, progress)
    return np.array([p for p, _ in pairs], float), np.array([h for _, h in pairs], bool)


def geometry_of(model: EyeModel) -> EyeGeometry:
    """The fit geometry a model was made with (its statistics cache is keyed by it)."""
    return EyeGeometry(
        fovea=model.fovea, detector=model.detector, grid_size=model.grid_size,
        no_face_guard=int(model.provenance.get("no_face_guard", 0)), observation=model.observation.kind,
    )


def fit_statistics(items: list[LabelledImage], model: EyeModel, stats_path: Path) -> np.ndarray:
    """The fit's per-image statistics of ``items``, in their order, from ``fit --stats``'s
    file (keyed by ``model``'s geometry).

    Raises
    ------
    ValueError
        If an image has none there (another fit's file).
    """
    cache = StatsCache(Path(stats_path), geometry_of(model))
    missing = [it.name for it in items if it.name not in cache.rows]
    if missing:
        raise ValueError(f"{len(missing)} images have no statistics in {stats_path} (e.g. {missing[0]}): "
                         "give the --stats file of this model's fit")
    return np.stack([cache.rows[it.name] for it in items])


def halves_pairs(
    items: list[LabelledImage], models: list[EyeModel], stats: np.ndarray, per_fold: int,
    options: SearchOptions, progress: bool = True, source: PairSource = first_face_pairs,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per model (the full one first, then its folds), the pairs of
    :func:`calibration_pairs` (its training images in halves, tables rebuilt from the fit's
    statistics ``stats``, :func:`fit_statistics`). The half models carry each model's
    calibrations (``calibration``, ``later_calibration``), so a source of later-face pairs
    sees the searches the calibrated model would make."""
    names = [it.name for it in items]
    out = []
    for model in models:
        held = held_out_names(model)
        train = np.array([i for i, n in enumerate(names) if n not in held])

        def model_for_half(idx: np.ndarray, model: EyeModel = model) -> EyeModel:
            use = np.zeros(len(items), bool)
            use[idx] = True
            tables, _ = fold_tables(stats, use, model.provenance.get("table_prior", "uniform"))
            half = build_model("inner", tables, geometry_of(model), model.kernel, {}, model.no_face_prior)
            return dataclasses.replace(half, calibration=model.calibration, later_calibration=model.later_calibration)

        out.append(calibration_pairs(items, model_for_half, train, per_fold, options, progress, source))
    return out


def held_out_pairs(
    items: list[LabelledImage], fold_models: list[EyeModel], options: SearchOptions, progress: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every fold model's pairs on the images it held out (and their crops).

    Parameters
    ----------
    fold_models : list of EyeModel
        ``fold_models[k]`` is fold k's model (``MODEL/folds/fold-k``).

    Returns
    -------
    p : (m,) float
    hits : (m,) bool
    fold : (m,) int
        The fold whose model searched the pair's image.
    """
    request = SearchRequest(options=dataclasses.replace(options, trace=False))
    ps, hits, fold = [], [], []
    for k, model in enumerate(fold_models):
        held = held_out_names(model)
        if not held:
            raise ValueError(f"fold {k}'s model has no held_out list: not a fold model of a fit with --folds")
        backend = Backend(model)
        for it in tqdm([it for it in items if it.name in held], desc=f"fold {k} held-out searches", unit="img",
                       disable=not progress):
            for p, hit in image_pairs(backend, it, request):
                ps.append(p)
                hits.append(hit)
                fold.append(k)
    return np.array(ps), np.array(hits, bool), np.array(fold)


REPORT_EVERY_LATER_FACE = IsotonicCalibration((0.0, 1.0), (1.0, 1.0))
"""A later-face "calibration" that reports every second face: while its pairs are collected,
every raw probability of a second face must be seen, not only those that would be reported."""


def calibrate_probabilities(
    items: list[LabelledImage], model_dir: Path, folds: int, options: SearchOptions, pairs: str = "halves",
    mapping: str = "platt", stats_path: Path | None = None, per_fold: int = 600, progress: bool = True,
    command: str = "", later_faces: bool = False,
) -> list[dict]:
    """Fit and store the calibration of ``model_dir`` and of each of its ``folds`` fold models.

    Parameters
    ----------
    pairs : {"halves", "folds"}
        Where the pairs come from (module docstring); ``halves`` needs ``stats_path`` and
        searches ``per_fold`` training images per model.
    mapping : {"platt", "isotonic"}
    command : str
        The command line, recorded in each model's provenance (``probability_calibration``).
    later_faces : bool
        Also fit ``later_calibration``, the map of the second and later faces
        (``max_faces`` > 1), on the second faces of searches by the half models (carrying
        the first faces' new calibration) on two-face composites of the same training
        images and on the images alone (:func:`~service.fit.composites.later_face_pairs`).
        Needs ``pairs="halves"``.

    Returns
    -------
    list of dict
        Per model: its folder, the stored calibration, the pairs used and their share of hits.
    """
    if pairs not in PAIR_SOURCES or mapping not in MAPS:
        raise ValueError(f"pairs must be one of {PAIR_SOURCES} and mapping one of {tuple(MAPS)}")
    if later_faces and pairs != "halves":
        raise ValueError("the later faces' calibration is fitted on the half models' searches: use --pairs halves")
    model_dir = Path(model_dir)
    folders = model_folders(model_dir, folds)
    models = [dataclasses.replace(EyeModel.load(f), calibration=None, later_calibration=None) for f in folders]
    if pairs == "halves":
        if stats_path is None:
            raise ValueError("the halves pairs rebuild tables from the fit's statistics: give --stats (the file of fit --stats)")
        stats = fit_statistics(items, models[0], stats_path)
        per_model = halves_pairs(items, models, stats, per_fold, options, progress)
    else:
        p, hits, fold = held_out_pairs(items, models[1:], options, progress)
        per_model = [(p, hits)] + [(p[fold != k], hits[fold != k]) for k in range(folds)]
    record = {"command": command, "pairs": pairs, "map": mapping}
    calibrated = []
    for model, (p, hits) in zip(models, per_model):
        provenance = {**model.provenance, "probability_calibration": {**record, "n_pairs": int(len(p))}}
        provenance.pop("later_probability_calibration", None)
        calibrated.append(dataclasses.replace(model, calibration=MAPS[mapping](p, hits), provenance=provenance))
    records = [{"model": f.name, "pairs": pairs, **m.calibration.to_dict(), "hit_rate": float(np.mean(h))}
               for f, m, (_, h) in zip(folders, calibrated, per_model)]
    if later_faces:
        passing = [dataclasses.replace(m, later_calibration=REPORT_EVERY_LATER_FACE) for m in calibrated]
        later = halves_pairs(items, passing, stats, per_fold, options, progress, later_face_pairs)
        for i, (m, (p, hits)) in enumerate(zip(calibrated, later)):
            if not len(p):  # no second face was ever found: nothing to fit, later faces keep the first map
                records[i]["later"] = None
                continue
            provenance = {**m.provenance, "later_probability_calibration": {
                **record, "n_pairs": int(len(p)), "source": "second faces on two-face composites and single images"}}
            calibrated[i] = dataclasses.replace(m, later_calibration=MAPS[mapping](p, hits), provenance=provenance)
            records[i]["later"] = {**calibrated[i].later_calibration.to_dict(), "hit_rate": float(np.mean(hits))}
    for folder, model in zip(folders, calibrated):
        model.save(folder)
    return records
