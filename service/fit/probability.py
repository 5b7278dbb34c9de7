"""Fitting the probability calibration of a model's folds on their training images only.

For each fold's model, the pairs (posterior of the most probable cell, was it a hit) come
from its *training* images, searched by models that did not see them: the training images
are split in two halves, each half's tables are built from the per-image statistics of
the fit (``fit --stats``), and each half's model searches a sample of the other half. Platt
scaling (:class:`~service.eye.calibration.ProbabilityCalibration`) is fitted on those
pairs by maximum likelihood (scipy). The held-out fold is never read.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

from ..engine.backend import Backend, SearchRequest
from ..eye.calibration import ProbabilityCalibration, log_odds
from ..eye.grid import Grid, cell_distance
from ..eye.model import EyeModel
from ..eye.results import SearchOptions
from .dataset import LabelledImage, read_gray
from .evaluate import HIT_RADIUS, face_free_crop
from .fitting import EyeGeometry, StatsCache, build_model, fold_tables
from .folds import fold_folder, held_out_names

FIT_EXTRA = "pip install 'digital-eye[fit]'"
"""How to install scipy for :func:`fit_platt`."""
INNER_SEED = 7
"""Seed of the split of each fold's training images into two halves."""


def fit_platt(p: np.ndarray, hits: np.ndarray) -> ProbabilityCalibration:
    """Maximum-likelihood ``a, b`` of ``P(hit) = sigmoid(a logit(p) + b)``.

    Parameters
    ----------
    p : (m,) float
        Posteriors of the most probable cell.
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


def calibration_pairs(
    items: list[LabelledImage],
    model_for_half: Callable[[np.ndarray], EyeModel],
    train: np.ndarray,
    per_fold: int,
    options: SearchOptions,
    progress: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """(posterior, hit) of up to ``per_fold`` training images, each searched by the model
    of the other half of ``train`` (indices into ``items``), and of their face-free crops
    (:func:`~service.fit.evaluate.face_free_crop`, never a hit): the calibrated probability
    is that of a real face at that place, in images with and without one."""
    rng = np.random.default_rng(INNER_SEED)
    order = rng.permutation(train)
    halves = (order[: len(order) // 2], order[len(order) // 2 :])
    request = SearchRequest(options=dataclasses.replace(options, trace=False))
    ps, hits = [], []
    for k in (0, 1):
        backend = Backend(model_for_half(halves[1 - k]))
        sample = halves[k][: per_fold // 2]
        for i in tqdm(sample, desc="calibration searches", unit="img", disable=not progress):
            it = items[int(i)]
            res = backend.answer(it.path.read_bytes(), request).result
            w, h = res.image_size
            truth = Grid(w, h, backend.model.grid_size).cell_of(it.cx, it.cy)
            ps.append(res.map_probability)
            hits.append(cell_distance(res.map_cell, truth) <= HIT_RADIUS)
            crop = face_free_crop(read_gray(it.path), it.box)
            if crop is not None and min(crop.shape) >= backend.model.grid_size:
                ps.append(backend.answer(crop, request).result.map_probability)
                hits.append(False)
    return np.array(ps), np.array(hits)


def geometry_of(model: EyeModel) -> EyeGeometry:
    """The fit geometry a model was made with (its statistics cache is keyed by it)."""
    return EyeGeometry(
        fovea=model.fovea, detector=model.detector, grid_size=model.grid_size,
        no_face_guard=int(model.provenance.get("no_face_guard", 0)), observation=model.observation.kind,
    )


def calibrate_probabilities(
    items: list[LabelledImage], model_dir: Path, folds: int, stats_path: Path, per_fold: int, options: SearchOptions,
    progress: bool = True,
) -> list[dict]:
    """Fit and store the calibration of ``model_dir`` and of each of its ``folds`` fold models.

    Returns
    -------
    list of dict
        Per model: its folder, the pairs used, ``a``, ``b`` and the share of hits.
    """
    model_dir = Path(model_dir)
    base = EyeModel.load(model_dir)
    cache = StatsCache(Path(stats_path), geometry_of(base))
    missing = [it.name for it in items if it.name not in cache.rows]
    if missing:
        raise ValueError(f"{len(missing)} images have no statistics in {stats_path} (e.g. {missing[0]}): "
                         "give the --stats file of this model's fit")
    stats = np.stack([cache.rows[it.name] for it in items])
    names = [it.name for it in items]
    records = []
    folders = [model_dir] + [fold_folder(model_dir, f) for f in range(folds)]
    for folder in folders:
        model = EyeModel.load(folder)
        held = held_out_names(model)
        train = np.array([i for i, n in enumerate(names) if n not in held])

        def model_for_half(idx: np.ndarray, model: EyeModel = model) -> EyeModel:
            use = np.zeros(len(items), bool)
            use[idx] = True
            tables, _ = fold_tables(stats, use, model.provenance.get("table_prior", "uniform"))
            return build_model("inner", tables, geometry_of(model), model.kernel, {}, model.no_face_prior)

        p, hits = calibration_pairs(items, model_for_half, train, per_fold, options, progress)
        cal = fit_platt(p, hits)
        dataclasses.replace(model, calibration=cal).save(folder)
        records.append({"model": folder.name, **cal.to_dict(), "hit_rate": float(np.mean(hits))})
    return records
