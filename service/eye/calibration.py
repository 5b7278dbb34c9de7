"""From the belief's posterior to a probability that means what it says.

The belief's posterior of its most probable cell is exact only if the observation model
is right; fitted tables with a pooled prior and independent cells are not, so the
posterior can be over- or under-confident. Platt scaling (Platt, "Probabilistic outputs
for support vector machines", 1999) maps its log-odds ``z = log(p / (1 - p))`` to
``P(hit) = 1 / (1 + exp(-(a z + b)))``, with ``a, b`` fitted on training images
(:mod:`service.fit.probability`). With a calibration, a face is reported when its
calibrated probability reaches :data:`FACE_DECISION`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
        return {"a": self.a, "b": self.b, "n": self.n}

    @classmethod
    def from_dict(cls, d: dict) -> "ProbabilityCalibration":
        return cls(float(d["a"]), float(d["b"]), int(d.get("n", 0)))
