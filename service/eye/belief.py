"""The belief over where the face is (eq. 9), plus an explicit "no face" hypothesis.

The paper assumes exactly one face; a service cannot. Hypotheses here are "the face is in
cell j" (n*n of them) and "no face". The log-likelihood ratios of eq. 20 are measured
against "no face at j", so the likelihood of the whole observation under "no face" is the
common factor and its ratio is 1: the update adds each cell's ratio to that cell's log
belief and nothing to "no face" (eqs. 12, 18 in log space). Accumulated evidence is kept
separately from the prior so that found faces can be suppressed and the search resumed.
"""

from __future__ import annotations

import numpy as np

DEFAULT_NO_FACE_PRIOR = 0.5
"""Prior probability that the image holds no face (before any fixation)."""


def _logsumexp(x: np.ndarray) -> float:
    m = float(np.max(x))
    if not np.isfinite(m):
        return m
    return m + float(np.log(np.sum(np.exp(x - m))))


class Belief:
    """Posterior over ``n*n`` face cells and "no face", in log space.

    Parameters
    ----------
    n : int
        Grid side.
    no_face_prior : float
        Prior of "no face" in [0, 1); 0 recovers the paper's one-face model.

    Examples
    --------
    >>> b = Belief(3, no_face_prior=0.0)
    >>> b.update(np.log(np.array([[1, 1, 1], [1, 8, 1], [1, 1, 1.]])))
    >>> round(b.face_probabilities()[1, 1], 3)
    0.5
    """

    def __init__(self, n: int, no_face_prior: float = DEFAULT_NO_FACE_PRIOR) -> None:
        if not 0.0 <= no_face_prior < 1.0:
            raise ValueError("no_face_prior must be in [0, 1)")
        self.n = n
        self.no_face_prior = no_face_prior
        self.evidence = np.zeros((n, n))
        self.suppressed = np.zeros((n, n), bool)
        self._log_post: np.ndarray | None = None

    def update(self, log_likelihood_ratio: np.ndarray) -> None:
        """Add one observation's evidence (eq. 18 / 20, static target).

        Parameters
        ----------
        log_likelihood_ratio : (n, n) float
        """
        self.evidence += log_likelihood_ratio
        self._log_post = None

    def suppress(self, mask: np.ndarray) -> None:
        """Rule out cells (a found face) and renormalise over the rest and "no face"."""
        self.suppressed |= np.asarray(mask, bool)
        self._log_post = None

    def _posterior(self) -> np.ndarray:
        """(n*n + 1,) log posterior; the last entry is "no face"."""
        if self._log_post is None:
            open_cells = ~self.suppressed
            k = int(open_cells.sum())
            log_cells = np.full((self.n, self.n), -np.inf)
            if k:
                face_prior = 1.0 - self.no_face_prior
                log_cells[open_cells] = np.log(face_prior / k) + self.evidence[open_cells]
            log_none = np.log(self.no_face_prior) if self.no_face_prior > 0 else -np.inf
            if not k and not np.isfinite(log_none):
                log_none = 0.0
            lp = np.append(log_cells.ravel(), log_none)
            self._log_post = lp - _logsumexp(lp)
        return self._log_post

    def probabilities(self) -> np.ndarray:
        """(n*n + 1,) float64: posterior of each cell (row-major) and, last, "no face"."""
        return np.exp(self._posterior())

    def face_probabilities(self) -> np.ndarray:
        """(n, n) float64: posterior of the face being in each cell (sums to 1 - P(no face))."""
        return self.probabilities()[:-1].reshape(self.n, self.n)

    def face_distribution(self) -> np.ndarray:
        """(n, n) float64: where the face is, given there is one (sums to 1). What the
        policies look at."""
        lp = self._posterior()[:-1]
        if not np.isfinite(lp).any():
            return np.full((self.n, self.n), 1.0 / (self.n * self.n))
        p = np.exp(lp - _logsumexp(lp))
        return p.reshape(self.n, self.n)

    def mass_near(self, cell: tuple[int, int], radius: float) -> float:
        """Posterior that the face lies within ``radius`` cells (Euclidean, between cell
        centres) of ``cell = (col, row)``: the probability of "a face at that place"."""
        rows, cols = np.mgrid[0 : self.n, 0 : self.n]
        near = np.hypot(cols - cell[0], rows - cell[1]) <= radius
        return float(self.face_probabilities()[near].sum())

    @property
    def no_face_probability(self) -> float:
        return float(np.exp(self._posterior()[-1]))

    def map_cell(self) -> tuple[int, int]:
        """``(col, row)`` of the most probable face cell."""
        row, col = divmod(int(np.argmax(self._posterior()[:-1])), self.n)
        return col, row

    def max_probability(self) -> float:
        """Largest posterior among all hypotheses, "no face" included."""
        return float(np.exp(np.max(self._posterior())))

    def entropy(self) -> float:
        """Shannon entropy of the posterior in nats (the negated reward of eq. 13)."""
        lp = self._posterior()
        p = np.exp(lp)
        ok = p > 0
        return float(-np.sum(p[ok] * lp[ok]))
