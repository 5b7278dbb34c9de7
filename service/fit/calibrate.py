"""The "no face" prior that makes a target share of face-free crops come out as a face.

With the default stop rules the fixations do not depend on the "no face" prior ``pi``, only
the final decision does: "face" iff ``log sum_j exp(E_j) / N > log(pi / (1 - pi))`` (``E``:
the accumulated evidence of every cell, ``N`` cells). So the evidence statistic of each
face-free crop is computed once, searching at the neutral prior 1/2 where the posterior
log-odds of "face" *is* that statistic, and the prior is set at its ``1 - target`` quantile.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..engine.backend import Backend, SearchRequest
from ..eye.results import SearchOptions
from .dataset import LabelledImage
from .evaluate import held_out_crops
from .folds import fold_models, update_models

NEUTRAL_PRIOR = 0.5
"""The "no face" prior at which the posterior log-odds of "face" equal the evidence statistic."""
MIN_NO_FACE_PROBABILITY = 1e-300
"""``P(no face)`` is clipped to ``[this, MAX_NO_FACE_PROBABILITY]`` before taking its log-odds."""
MAX_NO_FACE_PROBABILITY = 1 - 1e-16
"""See :data:`MIN_NO_FACE_PROBABILITY`."""
MAX_PRIOR = 0.999999
"""The calibrated prior never exceeds this (a prior of 1 would never call anything a face)."""


@dataclass(frozen=True)
class Calibration:
    """The calibrated "no face" prior and what it was computed from.

    Attributes
    ----------
    n_crops : int
        Face-free crops measured.
    target_false_positive_rate : float
    evidence_threshold : float
        The ``1 - target`` quantile of the crops' evidence log-odds.
    no_face_prior : float
        ``sigmoid(evidence_threshold)``, at most :data:`MAX_PRIOR`.
    false_positive_rate_at_neutral : float
        Share of crops called a face at the neutral prior 1/2.
    """

    n_crops: int
    target_false_positive_rate: float
    evidence_threshold: float
    no_face_prior: float
    false_positive_rate_at_neutral: float

    def record(self, command: str) -> dict:
        """The JSON record stored in each model's provenance (``no_face_calibration``)."""
        return {"command": command, "n_crops": self.n_crops,
                "target_false_positive_rate": self.target_false_positive_rate,
                "evidence_threshold": self.evidence_threshold, "no_face_prior": self.no_face_prior,
                "false_positive_rate_at_0.5": self.false_positive_rate_at_neutral}


def evidence_log_odds(no_face_probability: float) -> float:
    """``log((1 - p) / p)`` of a search's ``P(no face)`` at the neutral prior: the evidence statistic."""
    p = min(max(no_face_probability, MIN_NO_FACE_PROBABILITY), MAX_NO_FACE_PROBABILITY)
    return float(np.log1p(-p) - np.log(p))


def crop_evidence(
    items: list[LabelledImage], backends: list[Backend], fold_of: dict[str, int], options: SearchOptions
) -> np.ndarray:
    """(m,) float, sorted: the evidence statistic of the face-free crop of every item in a fold.

    Each crop is searched with the model of the fold that held its image out, at the
    neutral prior; items in no fold, without a crop, or with a crop smaller than the grid
    are left out.
    """
    neutral = SearchRequest(options=dataclasses.replace(options, no_face_prior=NEUTRAL_PRIOR))
    stats = [evidence_log_odds(backends[fold].answer(crop, neutral).result.no_face_probability)
             for fold, crop in held_out_crops(items, fold_of, backends[0].model.grid_size)]
    return np.sort(np.array(stats))


def prior_for_rate(evidence: np.ndarray, target_fpr: float) -> Calibration:
    """The prior whose decision threshold is the ``1 - target_fpr`` quantile of ``evidence``.

    Parameters
    ----------
    evidence : (m,) float
        Evidence statistics of face-free crops (:func:`crop_evidence`).
    target_fpr : float
        Share of the crops to be called a face.
    """
    threshold = float(np.quantile(evidence, 1.0 - target_fpr))
    prior = min(float(1.0 / (1.0 + np.exp(-threshold))), MAX_PRIOR)
    return Calibration(len(evidence), target_fpr, threshold, prior, float((evidence > 0).mean()))


def calibrate_no_face_prior(
    items: list[LabelledImage], root: Path, folds: int, options: SearchOptions, target_fpr: float
) -> Calibration:
    """Calibrate the prior of the model at ``root`` on the face-free crops of ``items``.

    Parameters
    ----------
    items : list of LabelledImage
        Images whose face-free crops calibrate (each answered by its hold-out fold's model).
    root : Path
        The model folder, with ``folds`` hold-out folds.
    options : SearchOptions
        How each crop is searched (the prior is replaced by the neutral one).
    target_fpr : float
    """
    models, fold_of = fold_models(root, items, folds)
    if any(m.calibration is not None for m in models):
        raise ValueError("this model has a probability calibration, fitted at its 'no face' prior: a new prior would "
                         "invalidate it; choose its face/no-face threshold with calibrate-decision instead")
    backends = [Backend(m) for m in models]
    return prior_for_rate(crop_evidence(items, backends, fold_of, options), target_fpr)


def store_prior(root: Path, folds: int, prior: float, record: dict) -> list[Path]:
    """Write ``prior`` (and ``record`` as ``no_face_calibration`` provenance) into the model at
    ``root`` and its ``folds`` fold models; returns the folders written."""
    return update_models(root, folds, lambda m: dataclasses.replace(
        m, no_face_prior=prior, provenance={**m.provenance, "no_face_calibration": record}))
