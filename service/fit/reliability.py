"""Does the face probability mean what it says? Reliability of reported probabilities.

A reported face's probability should be the chance that it is a real face at that place:
of the faces reported with probability about 0.8, about 80 % should be hits (the labelled
face within :data:`~service.fit.evaluate.HIT_RADIUS` cells). The expected calibration error
(ECE) is the gap between the two, averaged over bins of the reported probability and
weighted by how many faces fall in each bin (Guo et al., "On calibration of modern
neural networks", 2017).
"""

from __future__ import annotations

import numpy as np

ECE_BINS = 10
"""Equal-width bins of the reported probability over [0, 1]."""


def reliability(probabilities: np.ndarray, hits: np.ndarray, bins: int = ECE_BINS) -> tuple[float, list[dict]]:
    """Expected calibration error and the reliability diagram's points.

    Parameters
    ----------
    probabilities : (m,) float
        Reported face probabilities in [0, 1].
    hits : (m,) bool
        Whether each reported face is a hit.
    bins : int

    Returns
    -------
    ece : float
        ``sum_b n_b / m * |mean p_b - hit rate_b|`` (NaN without any face).
    points : list of dict
        Per non-empty bin: ``{"bin": [lo, hi], "n", "mean_probability", "hit_rate"}``.

    Examples
    --------
    >>> ece, pts = reliability(np.array([0.9, 0.9, 0.1]), np.array([True, False, False]))
    >>> round(ece, 3), len(pts)
    (0.3, 2)
    """
    p = np.clip(np.asarray(probabilities, float), 0.0, 1.0)
    h = np.asarray(hits, bool)
    if p.size == 0:
        return float("nan"), []
    which = np.minimum((p * bins).astype(int), bins - 1)
    ece, points = 0.0, []
    for b in range(bins):
        sel = which == b
        if not sel.any():
            continue
        mp, hr = float(p[sel].mean()), float(h[sel].mean())
        ece += sel.sum() / p.size * abs(mp - hr)
        points.append({"bin": [b / bins, (b + 1) / bins], "n": int(sel.sum()), "mean_probability": mp, "hit_rate": hr})
    return float(ece), points
