"""Radially symmetric kernels: the weights of the convolutional logistic policy.

Section IV-C: the logistic policy (eq. 19) has an N x N weight matrix theta; tying every
weight ``theta[k, i]`` to the Euclidean distance between fixation k and location i turns it
into a convolution with a rotationally symmetric kernel. For an ``n x n`` grid the distances
are ``sqrt(dx**2 + dy**2)`` with ``0 <= dx, dy <= n - 1``; there are 61 distinct ones for
11 x 11, as the paper says (its "28" for 7 x 7 counts (dx, dy) pairs; 25 = 0+25 = 9+16, so
there are 27 distinct distances).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

TOOLBOX_GAIN = 300.0
"""Softmax gain of the original toolbox's heuristic policy (NMPT ``ConvolutionalLogisticPolicy``)."""
TOOLBOX_BOX = 5
"""Side of the toolbox heuristic's Gaussian blur, in cells."""


@lru_cache(maxsize=16)
def distinct_sq_distances(n: int) -> np.ndarray:
    """(m,) int64: the sorted distinct values of ``dx**2 + dy**2`` on an ``n x n`` grid."""
    d = np.arange(n)
    return np.unique((d[:, None] ** 2 + d[None, :] ** 2).ravel())


@lru_cache(maxsize=16)
def tie_index(n: int) -> np.ndarray:
    """(n*n, n*n) int64: for fixation k and location i (flattened row-major), the index of
    their distance in :func:`distinct_sq_distances` -- the weight-tying bookkeeping."""
    rows, cols = np.divmod(np.arange(n * n), n)
    sq = (rows[:, None] - rows[None, :]) ** 2 + (cols[:, None] - cols[None, :]) ** 2
    idx = np.searchsorted(distinct_sq_distances(n), sq)
    idx.setflags(write=False)
    return idx


@dataclass(frozen=True)
class RadialKernel:
    """A radially symmetric policy kernel on an ``n x n`` grid.

    Parameters
    ----------
    n : int
        Grid side.
    weights : (m,) float64
        One weight per distinct distance, ``m = len(distinct_sq_distances(n))``.
    provenance : dict
        Where the weights came from (command, reward, FPOC, date ...).
    """

    n: int
    weights: np.ndarray
    provenance: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        w = np.array(self.weights, float).ravel()  # a copy: the kernel (and its cached theta) never changes
        w.flags.writeable = False
        if w.shape != (len(distinct_sq_distances(self.n)),):
            raise ValueError(
                f"a radial kernel on {self.n}x{self.n} needs "
                f"{len(distinct_sq_distances(self.n))} weights, got {w.size}"
            )
        object.__setattr__(self, "weights", w)

    @property
    def distances(self) -> np.ndarray:
        """(m,) float64: the Euclidean distances the weights belong to."""
        return np.sqrt(distinct_sq_distances(self.n).astype(float))

    def theta(self) -> np.ndarray:
        """(N, N) float64, N = n*n: the tied weight matrix of eq. 19 (row k = fixation k).

        Built once per kernel (a 441 x 441 gather took a few % of a small image's search)
        and returned read-only."""
        return self._theta

    @cached_property
    def _theta(self) -> np.ndarray:
        t = self.weights[tie_index(self.n)]
        t.flags.writeable = False
        return t

    def image(self) -> np.ndarray:
        """(2n-1, 2n-1) float64: the kernel as a 2-D filter centred on offset (0, 0)."""
        d = np.arange(-(self.n - 1), self.n)
        sq = d[:, None] ** 2 + d[None, :] ** 2
        return self.weights[np.searchsorted(distinct_sq_distances(self.n), sq)]

    def scores(self, belief: np.ndarray) -> np.ndarray:
        """Policy logits ``theta^k . b`` for every fixation k (eq. 19 with phi(b) = b).

        Parameters
        ----------
        belief : (n, n) or (..., n*n) float
            Probability of the target at each cell.

        Returns
        -------
        (n, n) or (..., n*n) float64
        """
        b = np.asarray(belief, float)
        if b.shape == (self.n, self.n):
            return (self.theta() @ b.ravel()).reshape(self.n, self.n)
        return b @ self.theta().T

    @staticmethod
    def tie_gradient(n: int, grad_theta: np.ndarray) -> np.ndarray:
        """Sum a full (N, N) gradient over tied entries: (m,) gradient of the weights."""
        return np.bincount(
            tie_index(n).ravel(),
            weights=np.asarray(grad_theta, float).ravel(),
            minlength=len(distinct_sq_distances(n)),
        )

    @classmethod
    def from_profile(
        cls, n: int, f: Callable[[np.ndarray], np.ndarray], provenance: dict | None = None
    ) -> "RadialKernel":
        """Build a kernel from a radial profile ``f(distance) -> weight``."""
        d = np.sqrt(distinct_sq_distances(n).astype(float))
        return cls(n, np.asarray(f(d), float), provenance or {})

    @classmethod
    def toolbox_heuristic(cls, n: int, gain: float = TOOLBOX_GAIN, box: int = TOOLBOX_BOX) -> "RadialKernel":
        """The original toolbox's heuristic: blur the belief with a ``box x box`` Gaussian
        (OpenCV's default sigma for that size), scaled by a softmax ``gain``.

        A 5 x 5 box holds exactly the offsets with distance <= sqrt(8), so the kernel is
        radial: the Gaussian inside, zero outside.
        """
        sigma = 0.3 * ((box - 1) * 0.5 - 1) + 0.8
        reach = np.hypot(box // 2, box // 2)

        def profile(d: np.ndarray) -> np.ndarray:
            return np.where(d <= reach + 1e-9, gain * np.exp(-(d**2) / (2 * sigma**2)), 0.0)

        return cls.from_profile(
            n,
            profile,
            {"kind": "toolbox-heuristic", "gaussian_box": box, "sigma": sigma, "gain": gain},
        )

    def save(self, path: str | Path) -> None:
        """Write ``path`` (.npz) with the weights and the provenance as JSON."""
        np.savez(
            Path(path),
            n=np.int64(self.n),
            weights=self.weights,
            provenance=np.array(json.dumps(self.provenance, sort_keys=True)),
        )

    @classmethod
    def load(cls, path: str | Path) -> "RadialKernel":
        """Read a kernel written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as z:
            return cls(int(z["n"]), z["weights"], json.loads(str(z["provenance"])))
