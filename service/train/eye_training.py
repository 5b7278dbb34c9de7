"""Learning where the digital eye should look: the trained kernel.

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
from ..sim.policies import BatchConvolutionalPolicy
from ..sim.policy_gradient import TrainOptions, TrainResult, train

FINAL_EPOCHS = 10
"""The kernel's provenance reports the mean return of the first and of the last this many epochs."""


class MultinomialEyeEnv:
    """The digital eye simulated from its fitted tables; implements ``SearchEnv``.

    Counts are drawn from, and the belief is updated with, the eye's own observation model
    (:meth:`~service.eye.observation.MultinomialObservationModel.batch_sample_counts`,
    :meth:`~service.eye.observation.MultinomialObservationModel.batch_log_likelihood_ratio`);
    this class adds only the batch of episodes and the stop rule.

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
        """Counts per cell for each episode's fixation ``actions`` (E,): (E, N) int64, eqs. 21-22."""
        return self.observation.batch_sample_counts(self.targets, actions, rng)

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
        llr = self.observation.batch_log_likelihood_ratio(a, counts)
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
    epochs, episodes, lr, beta : see :class:`~service.sim.policy_gradient.TrainOptions`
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

    def policy_gradient(self, epochs: int | None = None) -> TrainOptions:
        """The policy gradient's options (infomax reward, no entropy stop) for ``epochs``
        (default: all of them)."""
        return TrainOptions(
            epochs=self.epochs if epochs is None else epochs,
            episodes=self.episodes,
            beta=self.beta,
            lr=self.lr,
            horizon=self.horizon,
            reward="infomax",
            stop_entropy=None,
        )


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
    policy = BatchConvolutionalPolicy(start)
    result = train(env, policy, options.policy_gradient(), rng, progress=progress, desc="eye kernel (infomax)")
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
            "final_return": float(result.returns[-FINAL_EPOCHS:].mean()),
            "initial_return": float(result.returns[:FINAL_EPOCHS].mean()),
        },
    )
    return kernel, result
