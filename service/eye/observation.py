"""The multinomial observation model of the MI-POMDP (Section V-B, V-C, eqs. 21-22).

Each cell's count is an independent draw from one of ``2 * n * n`` multinomials over
``{0, ..., C_max}``, chosen by whether the face is in that cell and by the cell's
``(|dy|, |dx|)`` offset from the fixation. The table ``T[presence, |dy|, |dx|, count]``
starts at ones (a uniform Dirichlet prior) and is incremented by fixating every grid point
of every training image; the posterior-mean estimates are its normalised rows.

Note: the paper prints eq. 22 with ``T[0, ...]`` in the denominator; the normalisation of
``P(O_i = C | S = i)`` is over ``T[1, ...]``, which is what is implemented.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class MultinomialObservationModel:
    """Fitted count tables.

    Parameters
    ----------
    tables : (2, n, n, C+1) float64
        Dirichlet counts ``T[presence, |dy|, |dx|, count]`` (prior ones included).
    """

    tables: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.tables, float)
        if t.ndim != 4 or t.shape[0] != 2 or t.shape[1] != t.shape[2]:
            raise ValueError(f"tables must be (2, n, n, C+1), got {t.shape}")
        if np.any(t <= 0):
            raise ValueError("tables must be positive (they include the Dirichlet prior)")
        object.__setattr__(self, "tables", t)

    @property
    def n(self) -> int:
        return self.tables.shape[1]

    @property
    def count_cap(self) -> int:
        return self.tables.shape[3] - 1

    @cached_property
    def probabilities(self) -> np.ndarray:
        """(2, n, n, C+1): ``P(O_j = c | presence, |dy|, |dx|)``, eqs. 21-22."""
        return self.tables / self.tables.sum(axis=3, keepdims=True)

    @cached_property
    def log_ratio_table(self) -> np.ndarray:
        """(n, n, C+1): ``log P(c | face at j) - log P(c | no face at j)``."""
        p = self.probabilities
        return np.log(p[1]) - np.log(p[0])

    @cached_property
    def _offsets(self) -> np.ndarray:
        """(n, n) int: ``|i - k|`` for every pair of indices along one axis."""
        i = np.arange(self.n)
        return np.abs(i[:, None] - i[None, :])

    def log_likelihood_ratio(self, fixation: tuple[int, int], counts: np.ndarray) -> np.ndarray:
        """Evidence of one observation for each cell (the likelihood ratio of eq. 20).

        Parameters
        ----------
        fixation : (col, row)
        counts : (n, n) int
            Capped counts per cell.

        Returns
        -------
        (n, n) float64
            ``log p(o_j | S = j, A = k) - log p(o_j | S != j, A = k)``: adding it to the
            log belief of every cell is the static-target update (eqs. 12, 18, 20).
        """
        col, row = fixation
        dy = self._offsets[row][:, None]
        dx = self._offsets[col][None, :]
        c = np.minimum(np.asarray(counts, np.intp), self.count_cap)
        return self.log_ratio_table[dy, dx, c]

    def sample_counts(self, face: tuple[int, int], fixation: tuple[int, int], rng: np.random.Generator, size: int = 1) -> np.ndarray:
        """Draw observations from the model (the generative direction).

        Returns
        -------
        (size, n, n) int64
        """
        n = self.n
        col, row = fixation
        dy = self._offsets[row][:, None] * np.ones((1, n), int)
        dx = self._offsets[col][None, :] * np.ones((n, 1), int)
        presence = np.zeros((n, n), int)
        presence[face[1], face[0]] = 1
        p = self.probabilities[presence, dy, dx]  # (n, n, C+1)
        cdf = np.cumsum(p, axis=-1)
        u = rng.random((size, n, n, 1))
        return (u > cdf[None]).sum(axis=-1)

    @staticmethod
    def increments(face: tuple[int, int], fixation_counts: np.ndarray, count_cap: int) -> np.ndarray:
        """One image's contribution to the tables (Section V-C).

        Parameters
        ----------
        face : (col, row)
            The labelled face's cell.
        fixation_counts : (n*n, n, n) int
            Capped counts for every fixation (row-major fixation index).
        count_cap : int

        Returns
        -------
        (2, n, n, C+1) int64
            For every fixation k and cell j: ``+1`` at ``[j is face, |dy|, |dx|, count]``.
        """
        nn, n, _ = fixation_counts.shape
        k_rows, k_cols = np.divmod(np.arange(nn), n)
        j = np.arange(n)
        dy = np.abs(j[None, :, None] - k_rows[:, None, None])  # (nn, n, 1)
        dx = np.abs(j[None, None, :] - k_cols[:, None, None])  # (nn, 1, n)
        dy = np.broadcast_to(dy, fixation_counts.shape)
        dx = np.broadcast_to(dx, fixation_counts.shape)
        presence = np.zeros((n, n), np.int64)
        presence[face[1], face[0]] = 1
        presence = np.broadcast_to(presence, fixation_counts.shape)
        c = np.minimum(fixation_counts, count_cap)
        flat = ((presence * n + dy) * n + dx) * (count_cap + 1) + c
        return np.bincount(flat.ravel(), minlength=2 * n * n * (count_cap + 1)).reshape(2, n, n, count_cap + 1)

    @classmethod
    def from_increments(cls, total: np.ndarray) -> "MultinomialObservationModel":
        """Tables = uniform Dirichlet prior (ones) + summed increments."""
        return cls(np.asarray(total, float) + 1.0)
