"""The multinomial observation model of the MI-POMDP (Section V-B, V-C, eqs. 21-22).

Each cell's symbol (its count, or count x confidence bin: :mod:`service.eye.symbols`) is an
independent draw from one of ``2 * n * n`` multinomials over ``{0, ..., K-1}``, chosen by
whether the face is in that cell and by the cell's ``(|dy|, |dx|)`` offset from the
fixation. The table ``T[presence, |dy|, |dx|, symbol]``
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
    tables : (2, n, n, K) float64
        Dirichlet counts ``T[presence, |dy|, |dx|, symbol]`` (prior ones included); with
        the paper's count alphabet ``K = C_max + 1``.
    """

    tables: np.ndarray

    kind = "fixation"
    """How :func:`~service.eye.search.search` counts evidence: per fixation, every patch
    again (the paper's model; see :mod:`service.eye.patch_observation` for the other)."""

    def __post_init__(self) -> None:
        t = np.asarray(self.tables, float)
        if t.ndim != 4 or t.shape[0] != 2 or t.shape[1] != t.shape[2]:
            raise ValueError(f"tables must be (2, n, n, K), got {t.shape}")
        if np.any(t <= 0):
            raise ValueError("tables must be positive (they include the Dirichlet prior)")
        object.__setattr__(self, "tables", t)

    @property
    def n(self) -> int:
        return self.tables.shape[1]

    @property
    def n_symbols(self) -> int:
        """Alphabet size ``K``."""
        return self.tables.shape[3]

    @cached_property
    def probabilities(self) -> np.ndarray:
        """(2, n, n, K): ``P(O_j = c | presence, |dy|, |dx|)``, eqs. 21-22."""
        return self.tables / self.tables.sum(axis=3, keepdims=True)

    @cached_property
    def log_ratio_table(self) -> np.ndarray:
        """(n, n, K): ``log P(c | face at j) - log P(c | no face at j)``."""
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
            Per-cell symbols (capped counts with the paper's alphabet).

        Returns
        -------
        (n, n) float64
            ``log p(o_j | S = j, A = k) - log p(o_j | S != j, A = k)``: adding it to the
            log belief of every cell is the static-target update (eqs. 12, 18, 20).
        """
        col, row = fixation
        dy = self._offsets[row][:, None]
        dx = self._offsets[col][None, :]
        c = np.minimum(np.asarray(counts, np.intp), self.n_symbols - 1)
        return self.log_ratio_table[dy, dx, c]

    def evidence(self, fixation: tuple[int, int], fixation_symbols: np.ndarray, new_patches: list) -> np.ndarray:
        """The log-likelihood ratios one fixation adds: :meth:`log_likelihood_ratio` of its
        summed symbols (the paper counts every patch at every fixation; ``new_patches`` is
        not used)."""
        return self.log_likelihood_ratio(fixation, fixation_symbols)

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
        p = self.probabilities[presence, dy, dx]  # (n, n, K)
        cdf = np.cumsum(p, axis=-1)
        u = rng.random((size, n, n, 1))
        return (u > cdf[None]).sum(axis=-1)

    @cached_property
    def _cdf(self) -> np.ndarray:
        """(2, n, n, K): the cumulative sums of :attr:`probabilities` over the symbols."""
        return np.cumsum(self.probabilities, axis=-1)

    def _batch_offsets(self, fixations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(|dy|, |dx|)``, each (E, n*n) int: every cell's offset from each fixation."""
        n = self.n
        rows, cols = np.divmod(np.arange(n * n), n)
        k_rows, k_cols = np.divmod(np.asarray(fixations, np.intp), n)
        return np.abs(rows[None, :] - k_rows[:, None]), np.abs(cols[None, :] - k_cols[:, None])

    def batch_log_likelihood_ratio(self, fixations: np.ndarray, symbols: np.ndarray) -> np.ndarray:
        """:meth:`log_likelihood_ratio` for ``E`` searches at once, cells flattened row-major.

        Parameters
        ----------
        fixations : (E,) int
            Each search's fixated cell, ``row * n + col``.
        symbols : (E, n*n) int
            Each search's per-cell symbols under that fixation.

        Returns
        -------
        (E, n*n) float64
            The evidence of eq. 20 for every cell of every search.
        """
        dy, dx = self._batch_offsets(fixations)
        c = np.minimum(np.asarray(symbols, np.intp), self.n_symbols - 1)
        return self.log_ratio_table[dy, dx, c]

    def batch_sample_counts(self, faces: np.ndarray, fixations: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """:meth:`sample_counts` for ``E`` searches at once, cells flattened row-major.

        One uniform draw per cell, in the order of searches then cells, so the stream is
        that of :meth:`sample_counts` called once per search with ``size=1``.

        Parameters
        ----------
        faces : (E,) int
            Each search's face cell, ``row * n + col``.
        fixations : (E,) int
            Each search's fixated cell, ``row * n + col``.
        rng : numpy.random.Generator

        Returns
        -------
        (E, n*n) int64
            Symbols drawn from the rows of eqs. 21-22 (at most ``K - 1``, also when the
            rounded cumulative probabilities end just below 1).
        """
        dy, dx = self._batch_offsets(fixations)
        presence = (np.arange(self.n * self.n)[None, :] == np.asarray(faces)[:, None]).astype(np.intp)
        cdf = self._cdf[presence, dy, dx]  # (E, n*n, K)
        u = rng.random(cdf.shape[:2] + (1,))
        return np.minimum((u > cdf).sum(axis=-1), self.n_symbols - 1)

    @staticmethod
    def increments(face: tuple[int, int], fixation_counts: np.ndarray, n_symbols: int, guard: int = 0) -> np.ndarray:
        """One image's contribution to the tables (Section V-C).

        Parameters
        ----------
        face : (col, row)
            The labelled face's cell.
        fixation_counts : (n*n, n, n) int
            Symbols for every fixation (row-major fixation index).
        n_symbols : int
            Alphabet size ``K``.
        guard : int
            Cells within this Chebyshev distance of the face (but not the face's own) are
            left out of the "no face" counts: the face's own box often centres one cell off
            its label, and counting that as "no face here" would make a confident box look
            common where there is no face (0 = the paper: every other cell counts).

        Returns
        -------
        (2, n, n, K) int64
            For every fixation k and cell j: ``+1`` at ``[j is face, |dy|, |dx|, symbol]``.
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
        c = np.minimum(fixation_counts, n_symbols - 1)
        flat = ((presence * n + dy) * n + dx) * n_symbols + c
        if guard > 0:
            near = np.maximum(np.abs(j[:, None] - face[1]), np.abs(j[None, :] - face[0])) <= guard
            near[face[1], face[0]] = False
            flat = flat[:, ~near]
        return np.bincount(flat.ravel(), minlength=2 * n * n * n_symbols).reshape(2, n, n, n_symbols)

    @classmethod
    def from_increments(cls, total: np.ndarray) -> "MultinomialObservationModel":
        """Tables = uniform Dirichlet prior (ones) + summed increments."""
        return cls(np.asarray(total, float) + 1.0)
