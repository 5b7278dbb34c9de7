"""The face/no-face decision of a calibrated model, chosen on face-free crops.

A calibrated model (:mod:`service.eye.calibration`) reports a face when its calibrated
probability reaches the model's ``face_decision`` (0.5 by default: more likely a hit than
not). The calibration is fitted on images that all have a face, so it says nothing about
how often an image *without* one comes out as a face; that is set here. Each face-free crop
(:func:`~service.fit.evaluate.face_free_crop`) is searched once by the model of the fold
that held its image out, and the calibrated probability of its most probable place is kept
(the fixations do not depend on the decision, so one search serves every threshold). The
threshold is the smallest of :data:`CANDIDATES` whose share of crops at or above it is at
most the target: a given rate, or the full scan's own rate on the same crops plus a margin.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..engine.backend import Backend, SearchRequest
from ..eye.calibration import FACE_DECISION
from ..eye.results import FULL, MIPOMDP, SearchOptions
from .dataset import LabelledImage
from .evaluate import held_out_crops
from .folds import fold_models, update_models

CANDIDATES = tuple(round(FACE_DECISION + 0.05 * k, 2) for k in range(10))
"""The thresholds tried, 0.50 to 0.95: never below "more likely a hit than not"."""


@dataclass(frozen=True)
class CropScores:
    """What the face-free crops gave.

    Attributes
    ----------
    probability : (m,) float
        The calibrated probability of each crop's most probable place (the eye).
    full_face : (m,) bool
        Whether the full scan reported a face on the crop (empty when not measured).
    """

    probability: np.ndarray
    full_face: np.ndarray

    def rate_at(self, threshold: float) -> float:
        """Share of the crops the eye calls a face at ``threshold``."""
        return float((self.probability >= threshold).mean()) if self.probability.size else 0.0


@dataclass(frozen=True)
class Decision:
    """The chosen threshold and what it was chosen from (the ``face_decision`` provenance)."""

    threshold: float
    n_crops: int
    target_false_positive_rate: float
    full_false_positive_rate: float | None
    rates: dict[str, float]

    def record(self, command: str) -> dict:
        return {"command": command, "face_decision": self.threshold, "n_crops": self.n_crops,
                "target_false_positive_rate": round(self.target_false_positive_rate, 6),
                "full_false_positive_rate": self.full_false_positive_rate, "false_positive_rate_by_threshold": self.rates}


def score_crops(items: list[LabelledImage], backends: list[Backend], fold_of: dict[str, int],
                options: SearchOptions, with_full: bool, progress: bool = True) -> CropScores:
    """Search the face-free crop of every item held out by a fold (see the module docstring).

    Items in no fold, without a crop, or with a crop smaller than the grid are left out.

    Raises
    ------
    ValueError
        If a fold model has no probability calibration (the threshold is on its scale).
    """
    if any(b.model.calibration is None for b in backends):
        raise ValueError("the decision threshold is on the calibrated probability: run calibrate-probability first")
    eye = SearchRequest(MIPOMDP, dataclasses.replace(options, trace=False))
    full = SearchRequest(FULL, dataclasses.replace(options, trace=False))
    probability, full_face = [], []
    for fold, crop in held_out_crops(items, fold_of, backends[0].model.grid_size, progress):
        backend = backends[fold]
        res = backend.answer(crop, eye).result
        probability.append(float(backend.model.calibration(res.place_probability)))
        if with_full:
            full_face.append(bool(backend.answer(crop, full).result.faces))
    return CropScores(np.array(probability), np.array(full_face, bool))


def choose_threshold(scores: CropScores, target_fpr: float | None = None, within_full: float | None = None) -> Decision:
    """The smallest of :data:`CANDIDATES` whose crop rate is at most the target: ``target_fpr``,
    or the full scan's rate on the same crops + ``within_full`` (exactly one is given). The
    largest candidate if none reaches it."""
    if (target_fpr is None) == (within_full is None):
        raise ValueError("give exactly one of target_fpr and within_full")
    full_rate = None
    if within_full is not None:
        if not scores.full_face.size:
            raise ValueError("within_full needs the full scan's answers on the crops")
        full_rate = float(scores.full_face.mean())
        target_fpr = full_rate + within_full
    rates = {f"{t:.2f}": round(scores.rate_at(t), 6) for t in CANDIDATES}
    threshold = next((t for t in CANDIDATES if scores.rate_at(t) <= target_fpr + 1e-12), CANDIDATES[-1])
    return Decision(threshold, int(scores.probability.size), float(target_fpr), full_rate, rates)


def calibrate_decision(items: list[LabelledImage], root: Path, folds: int, options: SearchOptions,
                       target_fpr: float | None = None, within_full: float | None = None,
                       progress: bool = True) -> Decision:
    """Choose the decision threshold of the model at ``root`` on the face-free crops of ``items``."""
    models, fold_of = fold_models(root, items, folds)
    scores = score_crops(items, [Backend(m) for m in models], fold_of, options, within_full is not None, progress)
    return choose_threshold(scores, target_fpr, within_full)


def store_decision(root: Path, folds: int, threshold: float, record: dict) -> list[Path]:
    """Write ``threshold`` (and ``record`` as ``face_decision`` provenance) into the model at
    ``root`` and its ``folds`` fold models; returns the folders written."""
    return update_models(root, folds, lambda m: dataclasses.replace(
        m, face_decision=threshold, provenance={**m.provenance, "face_decision": record}))
