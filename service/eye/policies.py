"""Where to look next: fixation policies over the belief.

* :class:`ConvolutionalPolicy` -- the logistic policy of eq. 19 with ``phi(b) = b`` and
  weights tied by distance (Section IV-C): the belief filtered by a radially symmetric
  kernel, then the argmax, or a sample from the softmax.
* :class:`FixateMapPolicy` -- "fixate target": look at the most probable cell.
* :class:`RandomPolicy`, :class:`CenterPolicy` -- the paper's weak baselines.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .kernel import RadialKernel


class Policy(Protocol):
    """Maps a belief to the next fixation."""

    def choose(self, belief: np.ndarray, rng: np.random.Generator, exclude: np.ndarray | None = None) -> tuple[int, int]:
        """Next fixation ``(col, row)`` for ``belief`` ``(n, n)`` (sums to 1), never a cell
        where ``exclude`` ``(n, n) bool`` is set (inhibition of return)."""
        ...


def _cell(index: int, n: int) -> tuple[int, int]:
    row, col = divmod(int(index), n)
    return col, row


def _argmax(scores: np.ndarray, exclude: np.ndarray | None) -> int:
    """Index of the largest score, skipping excluded cells (unless all are excluded)."""
    if exclude is not None:
        ex = np.asarray(exclude, bool).ravel()
        if ex.any() and not ex.all():
            scores = np.where(ex, -np.inf, scores)
    return int(np.argmax(scores))


TIE_EPS = 1e-9
"""Relative size of the tie-break: far below any real difference of logits."""


def _center_tie_break(n: int) -> np.ndarray:
    """(n*n,) tiny penalties growing with distance from the centre, so that exact ties
    (e.g. a uniform belief filtered by a kernel: every interior cell scores the same) go to
    the cell nearest the centre instead of to whatever floating-point rounding favours."""
    rows, cols = np.divmod(np.arange(n * n), n)
    c = (n - 1) / 2.0
    return TIE_EPS * np.hypot(rows - c, cols - c)


class ConvolutionalPolicy:
    """Eq. 19 with a radially tied weight matrix.

    Parameters
    ----------
    kernel : RadialKernel
    sample : bool
        Sample ``k ~ softmax(theta b)`` instead of taking the argmax.
    """

    def __init__(self, kernel: RadialKernel, sample: bool = False) -> None:
        self.kernel = kernel
        self.sample = sample
        self._theta = kernel.theta()
        self._tie_break = _center_tie_break(kernel.n)

    def choose(self, belief: np.ndarray, rng: np.random.Generator, exclude: np.ndarray | None = None) -> tuple[int, int]:
        logits = self._theta @ np.asarray(belief, float).ravel()
        if not self.sample:
            logits = logits - self._tie_break * (np.abs(logits).max() + 1.0)
            return _cell(_argmax(logits, exclude), self.kernel.n)
        z = np.exp(logits - logits.max())
        if exclude is not None:
            z[np.asarray(exclude).ravel()] = 0.0
            if z.sum() <= 0:
                z = (~np.asarray(exclude).ravel()).astype(float)
        return _cell(int(rng.choice(z.size, p=z / z.sum())), self.kernel.n)


class FixateMapPolicy:
    """Look at the most probable face cell ("fixate target", Section IV-E)."""

    def choose(self, belief: np.ndarray, rng: np.random.Generator, exclude: np.ndarray | None = None) -> tuple[int, int]:
        b = np.asarray(belief, float)
        return _cell(_argmax(b.ravel(), exclude), b.shape[0])


class RandomPolicy:
    """A uniformly random cell."""

    def choose(self, belief: np.ndarray, rng: np.random.Generator, exclude: np.ndarray | None = None) -> tuple[int, int]:
        n = np.asarray(belief).shape[0]
        if exclude is None or not np.asarray(exclude).any() or np.asarray(exclude).all():
            return _cell(int(rng.integers(n * n)), n)
        free = np.flatnonzero(~np.asarray(exclude).ravel())
        return _cell(int(rng.choice(free)), n)


class CenterPolicy:
    """Always the centre cell: finds central faces quickly, peripheral ones never."""

    def choose(self, belief: np.ndarray, rng: np.random.Generator, exclude: np.ndarray | None = None) -> tuple[int, int]:
        n = np.asarray(belief).shape[0]
        return n // 2, n // 2


def make_policy(name: str, kernel: RadialKernel, sample: bool = False) -> Policy:
    """The policy called ``name`` (one of :data:`service.eye.results.POLICIES`)."""
    if name == "kernel":
        return ConvolutionalPolicy(kernel, sample)
    if name == "map":
        return FixateMapPolicy()
    if name == "random":
        return RandomPolicy()
    if name == "center":
        return CenterPolicy()
    raise ValueError(f"unknown policy {name!r}")
