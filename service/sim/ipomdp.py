"""The I-POMDP: Najemnik & Geisler's visual search as a POMDP (Section III), batched.

A target sits, uniformly at random and forever (no dynamics), in one of the ``N = n*n``
cells of an ``n x n`` grid. Fixating cell ``k`` yields one observation per cell ``j``
(eq. 16)::

    o_j = delta(S, j) * d(e(j, k)) + Z_j,        Z_j ~ N(0, 1) i.i.d.

and the posterior over the target's cell is (eqs. 17-18)::

    b'_i  propto  exp(alpha_{i,k} d_{i,k}) b_i,   alpha_{i,k} = o_i - d_{i,k} / 2

which :func:`log_belief_update` applies in log space.

Environment interface
---------------------
The trainer (:mod:`service.sim.policy_gradient`) and the evaluation code only use this
small, generic, batched interface (see :class:`SearchEnv`), so another observation model --
e.g. the digital eye's multinomial MI-POMDP -- plugs in by implementing the same methods:

* ``n`` (grid side) and ``N`` (number of cells/actions),
* ``reset(n_episodes, rng, targets=None) -> belief (E, N)``: new hidden targets, prior belief,
* ``step(actions (E,), rng) -> (belief (E, N), info)``: fixate, sample an observation, update,
* ``targets`` ``(E,)``: the hidden targets of the current batch (for scoring only).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from .fpoc import FPOC, discriminability_matrix


class SearchEnv(Protocol):
    """A batched search POMDP over an ``n x n`` grid (see module docstring)."""

    n: int
    N: int
    targets: np.ndarray

    def reset(
        self, n_episodes: int, rng: np.random.Generator, targets: np.ndarray | None = None
    ) -> np.ndarray: ...

    def step(self, actions: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, Any]]: ...


def normalise_log(log_b: np.ndarray) -> np.ndarray:
    """(E, N): subtract the row-wise log-sum-exp so that ``exp`` of each row sums to 1."""
    m = log_b.max(axis=-1, keepdims=True)
    return log_b - (m + np.log(np.exp(log_b - m).sum(axis=-1, keepdims=True)))


def log_belief_update(log_b: np.ndarray, obs: np.ndarray, d_k: np.ndarray) -> np.ndarray:
    """Eq. 18 in log space: ``log b'_i = log b_i + (o_i - d_ik / 2) d_ik - log Z``.

    Parameters
    ----------
    log_b : (E, N) float
        Current log belief (normalised).
    obs : (E, N) float
        Observations ``o`` made under each episode's fixation.
    d_k : (E, N) float
        ``d_{i,k}`` for each episode's fixation k: row k of the discriminability matrix.

    Returns
    -------
    (E, N) float64
        The normalised log posterior.
    """
    return normalise_log(log_b + (obs - 0.5 * d_k) * d_k)


class GaussianIPOMDP:
    """Batched I-POMDP with Gaussian observations (eq. 16) and a static target.

    Parameters
    ----------
    n : int
        Grid side (7 or 11 in the paper); ``N = n*n`` cells, actions and observations.
    fpoc : FPOC
        Discriminability ``d(e)`` at eccentricity ``e`` (cells), see :mod:`.fpoc`.

    Attributes
    ----------
    D : (N, N) float64
        ``D[k, j] = d(e(j, k))``.
    targets : (E,) int64
        Hidden target cells of the current batch (set by :meth:`reset`).
    log_belief : (E, N) float64
        Current log belief.
    """

    def __init__(self, n: int, fpoc: FPOC) -> None:
        self.n = int(n)
        self.N = self.n * self.n
        self.fpoc = fpoc
        self.D = discriminability_matrix(self.n, fpoc)
        self.targets = np.zeros(0, np.int64)
        self.log_belief = np.zeros((0, self.N))

    def reset(
        self, n_episodes: int, rng: np.random.Generator, targets: np.ndarray | None = None
    ) -> np.ndarray:
        """Start ``n_episodes`` searches: uniform targets (or ``targets``), uniform prior.

        Returns
        -------
        (E, N) float64
            The prior belief, ``1/N`` everywhere.
        """
        if targets is None:
            targets = rng.integers(0, self.N, size=n_episodes)
        self.targets = np.asarray(targets, np.int64).copy()
        if self.targets.shape != (n_episodes,):
            raise ValueError(f"targets must have shape ({n_episodes},)")
        self.log_belief = np.full((n_episodes, self.N), -np.log(self.N))
        return np.exp(self.log_belief)

    def observe(self, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Eq. 16: (E, N) observations for fixations ``actions`` (E,).

        The unit noise is drawn in float32 (twice as fast; ample precision) and returned
        as float64.
        """
        E = len(self.targets)
        obs = rng.standard_normal((E, self.N), dtype=np.float32).astype(np.float64)
        obs[np.arange(E), self.targets] += self.D[actions, self.targets]
        return obs

    def step(self, actions: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, Any]]:
        """Fixate ``actions`` (E,), observe (eq. 16) and update the belief (eq. 18).

        Returns
        -------
        belief : (E, N) float64
            The posterior.
        info : dict
            ``observation`` (E, N) and ``log_belief`` (E, N).
        """
        actions = np.asarray(actions, np.int64)
        obs = self.observe(actions, rng)
        self.log_belief = log_belief_update(self.log_belief, obs, self.D[actions])
        return np.exp(self.log_belief), {"observation": obs, "log_belief": self.log_belief}
