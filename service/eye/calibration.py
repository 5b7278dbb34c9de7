"""From the belief's posterior to a probability that means what it says.

A face's raw probability is the belief's mass within :data:`PLACE_RADIUS` cells of its
cell (:meth:`~service.eye.belief.Belief.mass_near`): under the model, the probability of
"a real face at that place", the event a hit is scored by. It is exact only if the
observation model is right; fitted tables with a pooled prior, independent cells and (the
paper's model) patches counted at every fixation are not, so it can be over- or
under-confident. A calibration, fitted on training images (:mod:`service.fit.probability`),
maps it to the measured rate of hits:

- :class:`ProbabilityCalibration`, Platt scaling (Platt, "Probabilistic outputs for support
  vector machines", 1999): ``P(hit) = 1 / (1 + exp(-(a z + b)))`` of the log-odds
  ``z = log(p / (1 - p))``;
- :class:`IsotonicCalibration`, isotonic regression (Zadrozny & Elkan, "Transforming
  classifier scores into accurate multiclass probability estimates", 2002): a monotone
  step map, for raw probabilities whose relation to the hit rate is not logistic.

With a calibration, a face is reported when its calibrated probability reaches
:data:`FACE_DECISION`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PLACE_RADIUS = 1.5
"""Cells (between cell centres) within which a face is "at that place": the radius of a
face's raw probability and of a hit in the evaluation (the 8 neighbours and the cell)."""
FACE_DECISION = 0.5
"""A calibrated probability at or above this reports a face (more likely a hit than not)."""
CLIP = 1e-9
"""Posteriors are clipped to [CLIP, 1 - CLIP] before taking log-odds."""


def log_odds(p: np.ndarray | float) -> np.ndarray:
    """``log(p / (1 - p))``, with ``p`` clipped away from 0 and 1."""
    q = np.clip(np.asarray(p, float), CLIP, 1.0 - CLIP)
    return np.log(q) - np.log1p(-q)


@dataclass(frozen=True)
class ProbabilityCalibration:
    """Platt scaling of a posterior: ``P(hit) = sigmoid(a * logit(p) + b)``.

    Parameters
    ----------
    a, b : float
        Slope and intercept on the log-odds.
    n : int
        Training pairs it was fitted on (provenance).

    Examples
    --------
    >>> round(ProbabilityCalibration(1.0, 0.0)(0.8), 6)
    0.8
    """

    a: float
    b: float
    n: int = 0

    def __call__(self, p: float) -> float:
        return float(1.0 / (1.0 + np.exp(-(self.a * float(log_odds(p)) + self.b))))

    def to_dict(self) -> dict:
        return {"kind": "platt", "a": self.a, "b": self.b, "n": self.n}

    @classmethod
    def from_dict(cls, d: dict) -> "ProbabilityCalibration":
        return cls(float(d["a"]), float(d["b"]), int(d.get("n", 0)))


@dataclass(frozen=True)
class IsotonicCalibration:
    """A monotone (non-decreasing) step map of the raw probability, fitted by isotonic
    regression; between its knots it interpolates linearly, beyond them it is flat.

    Parameters
    ----------
    x, y : tuple of float
        The knots: raw probabilities (increasing) and their calibrated values.
    n : int
        Training pairs it was fitted on (provenance).

    Examples
    --------
    >>> c = IsotonicCalibration((0.2, 0.8), (0.1, 0.9))
    >>> c(0.0), round(c(0.5), 6), c(1.0)
    (0.1, 0.5, 0.9)
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    n: int = 0

    def __post_init__(self) -> None:
        if len(self.x) != len(self.y) or not self.x:
            raise ValueError("an isotonic calibration needs as many knots x as values y, at least one")

    def __call__(self, p: float) -> float:
        return float(np.interp(float(p), self.x, self.y))

    def to_dict(self) -> dict:
        return {"kind": "isotonic", "x": list(self.x), "y": list(self.y), "n": self.n}

    @classmethod
    def from_dict(cls, d: dict) -> "IsotonicCalibration":
        return cls(tuple(float(v) for v in d["x"]), tuple(float(v) for v in d["y"]), int(d.get("n", 0)))


Calibration = ProbabilityCalibration | IsotonicCalibration
"""A map from a face's raw probability to a calibrated one."""


def calibration_from_dict(d: dict) -> Calibration:
    """Read a stored calibration (``model.json``'s ``probability_calibration``); without a
    ``kind`` it is Platt scaling (the first stored form)."""
    kind = d.get("kind", "platt")
    if kind == "platt":
        return ProbabilityCalibration.from_dict(d)
    if kind == "isotonic":
        return IsotonicCalibration.from_dict(d)
    raise ValueError(f"unknown probability calibration kind {kind!r}")
