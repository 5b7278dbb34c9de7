"""Learning where the digital eye should look (issue: the trained kernel).

The fitted multinomial tables (eqs. 21-22) are a generative model of what the eye sees:
given the face's cell and a fixation, each cell's count is drawn from its table row. That
makes the digital eye a batched POMDP like the I-POMDP of Section IV, and the same policy
gradient (Section IV-A, eqs. 23-26) learns its radially tied convolutional kernel with the
infomax reward (eq. 13).

The episode obeys the stop rule that is deployed: the first repeated fixation ends the
search (the belief is then frozen), and the reward ``sum_j b_j log b_j`` keeps being paid on
the frozen belief until the horizon, so stopping while still uncertain costs reward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..eye.kernel import RadialKernel
from ..eye.observation import MultinomialObservationModel
from .policies_sim import ConvolutionalPolicy
from .policy_gradient import TrainOptions, TrainResult, train


class MultinomialEyeEnv:
    """The digital eye simulated from its fitted tables; implements ``SearchEnv``.

    Parameters
    ----------
    observation : MultinomialObservationModel
        Fitted tables: ``n x n`` grid, counts ``0 .. C_max``.
    stop_on_repeat : bool
        End an episode at its first repeated fixation (the deployed stop rule).

    Attributes
    ----------
    n, N : int
        Grid side and number of cells.
    targets : (E,) int64
        The hidden face cell of each episode (row-major index).
    done : (E,) bool
        Episodes that have stopped.
    """

    def __init__(self, observation: MultinomialObservationModel, stop_on_repeat: bool = True) -> None:
        self.observation = observation
        self.stop_on_repeat = stop_on_repeat
        self.n = observation.n
        self.N = self.n * self.n
        self._cdf = np.cumsum(observation.probabilities, axis=-1)  # (2, n, n, C+1)
        self._llr = observation.log_ratio_table  # (n, n, C+1)
        self._rows, self._cols = np.divmod(np.arange(self.N), self.n)
        self.targets = np.zeros(0, np.int64)

    def reset(self, n_episodes: int, rng: np.random.Generator, targets: np.ndarray | None = None) -> np.ndarray:
        """Start ``n_episodes`` searches with faces placed uniformly (or at ``targets``).

        Returns
        -------
        (E, N) float64
            The uniform prior belief.
        """
        E = n_episodes
        self.targets = rng.integers(self.N, size=E) if targets is None else np.asarray(targets, np.int64)
        self._log_b = np.zeros((E, self.N))
        self.visited = np.zeros((E, self.N), bool)
        self.done = np.zeros(E, bool)
        return np.full((E, self.N), 1.0 / self.N)

    def sample_counts(self, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Counts per cell for each episode's fixation: (E, N) int64, from eqs. 21-22."""
        ka_r, ka_c = np.divmod(np.asarray(actions, np.int64), self.n)
        dy = np.abs(self._rows[None, :] - ka_r[:, None])
        dx = np.abs(self._cols[None, :] - ka_c[:, None])
        presence = (np.arange(self.N)[None, :] == self.targets[:, None]).astype(np.int64)
        cdf = self._cdf[presence, dy, dx]  # (E, N, C+1)
        u = rng.random(cdf.shape[:2] + (1,))
        counts = (u > cdf).sum(axis=-1)
        return np.minimum(counts, self._cdf.shape[-1] - 1)

    def step(self, actions: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, Any]]:
        """Fixate, observe, update (eq. 18 / 20 in log space); stopped episodes stay frozen.

        Returns
        -------
        belief : (E, N) float64
        info : dict
            ``done`` (E,) bool, ``counts`` (E, N).
        """
        a = np.asarray(actions, np.int64)
        E = a.shape[0]
        idx = np.arange(E)
        if self.stop_on_repeat:
            self.done |= self.visited[idx, a]
        self.visited[idx, a] = True
        counts = self.sample_counts(a, rng)
        ka_r, ka_c = np.divmod(a, self.n)
        dy = np.abs(self._rows[None, :] - ka_r[:, None])
        dx = np.abs(self._cols[None, :] - ka_c[:, None])
        llr = self._llr[dy, dx, counts]
        llr[self.done] = 0.0
        self._log_b += llr
        lb = self._log_b - self._log_b.max(axis=1, keepdims=True)
        b = np.exp(lb)
        b /= b.sum(axis=1, keepdims=True)
        return b, {"done": self.done.copy(), "counts": counts}


@dataclass(frozen=True)
class EyeTrainOptions:
    """How the eye's kernel is trained.

    Parameters
    ----------
    epochs, episodes, lr, beta : see :class:`~service.learn.policy_gradient.TrainOptions`
    horizon : int
        Steps per episode (the deployed ``max_fixations``); after the stop rule fires the
        frozen belief keeps being rewarded until here.
    init_gain : float
        The start: the toolbox heuristic (Gaussian 5 x 5 blur) with this gain.
    stop_on_repeat : bool
        Train with the deployed stop rule.
    """

    epochs: int = 200
    episodes: int = 150
    lr: float = 0.02
    beta: float = 0.75
    horizon: int = 32
    init_gain: float = 30.0
    stop_on_repeat: bool = True


def train_eye_kernel(
    observation: MultinomialObservationModel,
    options: EyeTrainOptions,
    rng: np.random.Generator,
    progress: bool = True,
) -> tuple[RadialKernel, TrainResult]:
    """Policy gradient with the infomax reward on the simulated digital eye.

    Returns
    -------
    kernel : RadialKernel
        The learned weights, with provenance.
    result : TrainResult
        Learning curves.
    """
    env = MultinomialEyeEnv(observation, options.stop_on_repeat)
    start = RadialKernel.toolbox_heuristic(env.n, gain=options.init_gain)
    policy = ConvolutionalPolicy(start)
    topts = TrainOptions(
        epochs=options.epochs,
        episodes=options.episodes,
        beta=options.beta,
        lr=options.lr,
        horizon=options.horizon,
        reward="infomax",
        stop_entropy=None,
    )
    result = train(env, policy, topts, rng, progress=progress, desc="eye kernel (infomax)")
    kernel = RadialKernel(
        env.n,
        result.policy.params,
        {
            "kind": "policy-gradient",
            "reward": "infomax (eq. 13)",
            "environment": "digital eye simulated from the fitted multinomial tables",
            "stop_rule": "first repeated fixation" if options.stop_on_repeat else "none",
            "options": options.__dict__,
            "train_seconds": round(result.seconds, 1),
            "final_return": float(result.returns[-10:].mean()),
            "initial_return": float(result.returns[:10].mean()),
        },
    )
    return kernel, result
