"""The per-cell observation alphabet: what one fixation tells the eye about one cell.

The paper's observation is the number of raw Viola-Jones boxes whose centre falls in the
cell, capped at ``C_max`` (Section V-C): symbols ``0 .. C_max``. A detector that returns few
boxes *with confidences* (a CNN gives about one box per face) says little through a count
alone, so the alphabet generalises to ``count x confidence bin``: symbol 0 is "no box"; a cell
with ``c >= 1`` boxes (capped) whose best box scores in bin ``b`` is symbol
``1 + (c - 1) * B + b``. Either way every cell's symbol is one draw from a multinomial, so the
tables are fitted exactly as in eqs. 21-22 with ``K`` = :func:`n_symbols` categories.
"""

from __future__ import annotations

import numpy as np


def n_symbols(count_cap: int, confidence_bins: tuple[float, ...] = ()) -> int:
    """Alphabet size ``K``: ``C_max + 1`` counts, or ``1 + C_max * B`` with ``B`` bins."""
    return count_cap + 1 if not confidence_bins else 1 + count_cap * len(confidence_bins)


def check_bins(confidence_bins: tuple[float, ...]) -> None:
    """Bins are increasing lower edges in ``[0, 1]``; raises ``ValueError`` otherwise."""
    b = list(confidence_bins)
    if b != sorted(b) or len(set(b)) != len(b) or any(not 0.0 <= x <= 1.0 for x in b):
        raise ValueError(f"confidence_bins must be increasing edges in [0, 1], got {confidence_bins}")


def encode(counts: np.ndarray, best_score: np.ndarray, count_cap: int, confidence_bins: tuple[float, ...] = ()) -> np.ndarray:
    """Per-cell symbols of one fixation.

    Parameters
    ----------
    counts : (..., n, n) int
        Boxes per cell (uncapped), summed over the fixation's patches.
    best_score : (..., n, n) float
        The highest box score in each cell (ignored without bins).
    count_cap : int
        ``C_max``.
    confidence_bins : tuple of float
        Lower edges of the score bins; a score below the first edge falls in bin 0.

    Returns
    -------
    (..., n, n) int32
        Symbols in ``[0, K)``.
    """
    c = np.minimum(np.asarray(counts), count_cap).astype(np.int32)
    if not confidence_bins:
        return c
    nb = len(confidence_bins)
    b = np.clip(np.searchsorted(np.asarray(confidence_bins), best_score, side="right") - 1, 0, nb - 1)
    return np.where(c == 0, 0, 1 + (c - 1) * nb + b).astype(np.int32)


def describe(count_cap: int, confidence_bins: tuple[float, ...] = ()) -> list[str]:
    """Human-readable name of every symbol, e.g. ``["0", "1@0.30", "1@0.60", ...]``."""
    if not confidence_bins:
        return [str(c) for c in range(count_cap + 1)]
    return ["0"] + [f"{c}@{b:.2f}" for c in range(1, count_cap + 1) for b in confidence_bins]
