"""A policy trained on real looks: the digital eye replayed from recorded observations.

:class:`~service.train.eye_training.MultinomialEyeEnv` simulates the eye by *drawing* every
fixation's counts from the fitted tables (eqs. 21-22), a fresh independent draw at every
look. The real eye gets no fresh draws: the 21-cell patch is the whole image at every
fixation and neighbouring fixations share clamped patches. :class:`ReplayEyeEnv` instead
replays the symbols the real fovea and detector produced on training images
(:mod:`service.train.recorder`): an episode is one recorded image, its target the labelled
face's cell, and a fixation returns exactly the symbols the deployed search would read
there. The belief update (eq. 18/20 with the fitted tables' log-likelihood ratios) and the
stop rule (the first repeated fixation) are the deployed ones, so the same policy gradient
(Section IV-A, eqs. 23-26) with the infomax reward (eq. 13) learns the radial kernel on
real statistics.

Deployment. The search deploys the *argmax* of eq. 19 with a centre tie-break
(:class:`~service.eye.policies.ConvolutionalPolicy`); the policy gradient needs the
softmax. Two things bring training close to that deployment (both options of
:class:`ReplayTrainOptions`):

* ``deployed_start``: the first fixation of every training episode is the one the deployed
  argmax takes on the flat prior (a deterministic action: it adds nothing to the gradient,
  as its score ``onehot - p`` is 0), instead of a near-uniform sample;
* the start at the deployed heuristic's gain (300): the softmax of a peaked belief is then
  nearly its argmax, and the policy explores only among near-ties.

:func:`~service.train.replay_search.replay_search` is the deployed search on a recording (the real
:class:`~service.eye.belief.Belief`, policy and stop rule), so held-out comparisons of
kernels are exact and cheap: every kernel sees the same recorded looks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import numpy as np

from ..eye.kernel import RadialKernel, distinct_sq_distances
from ..eye.observation import MultinomialObservationModel
from ..eye.policies import ConvolutionalPolicy
from ..sim.policies import BatchConvolutionalPolicy
from ..sim.policy_gradient import TrainResult, train
from .eye_training import FINAL_EPOCHS, EyeTrainOptions, MultinomialEyeEnv
from .recorder import Recording

class ReplayEyeEnv(MultinomialEyeEnv):
    """The digital eye replayed from recorded looks; implements ``SearchEnv``.

    ``reset`` samples recorded images (uniformly, with replacement), the hidden target of
    each episode being its labelled face cell; ``step`` looks up the recorded symbols of
    the chosen fixation instead of drawing them. Belief update and stop rule are those of
    :class:`MultinomialEyeEnv` (the deployed ones).

    Parameters
    ----------
    observation : MultinomialObservationModel
        The fitted tables the belief update reads (the model the looks were recorded for).
    recording : Recording
        ``symbols (M, N, N)``, ``targets (M,)``.
    stop_on_repeat : bool

    Attributes
    ----------
    images : (E,) int64
        The recorded image of each episode.
    """

    def __init__(self, observation: MultinomialObservationModel, recording: Recording, stop_on_repeat: bool = True) -> None:
        super().__init__(observation, stop_on_repeat)
        if recording.n != observation.n:
            raise ValueError(f"recording is {recording.n}x{recording.n}, the tables {observation.n}x{observation.n}")
        if recording.n_images == 0:
            raise ValueError("an empty recording")
        self.recording = recording
        self.images = np.zeros(0, np.int64)

    def reset(
        self, n_episodes: int, rng: np.random.Generator, targets: np.ndarray | None = None,
        images: np.ndarray | None = None,
    ) -> np.ndarray:
        """Start ``n_episodes`` searches on recorded images (sampled, or ``images``).

        ``targets`` is not accepted: the target is the image's labelled face.

        Returns
        -------
        (E, N) float64
            The uniform prior belief.
        """
        if targets is not None:
            raise ValueError("a replayed episode's target is its image's labelled face; pass images=")
        self.images = (
            rng.integers(self.recording.n_images, size=n_episodes) if images is None else np.asarray(images, np.int64)
        )
        return super().reset(len(self.images), rng, targets=self.recording.targets[self.images])

    def sample_counts(self, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The recorded symbols (E, N) of each episode's image at its fixation ``actions``."""
        return self.recording.symbols[self.images, np.asarray(actions, np.int64)].astype(np.int64)


def deployed_first_fixation(kernel: RadialKernel) -> int:
    """The cell (row-major) the deployed argmax policy fixates first, on the flat prior."""
    n = kernel.n
    col, row = ConvolutionalPolicy(kernel).choose(np.full((n, n), 1.0 / (n * n)), np.random.default_rng(0))
    return row * n + col


def softplus(u: np.ndarray) -> np.ndarray:
    """``log(1 + exp(u))``, elementwise and overflow-safe."""
    return np.logaddexp(0.0, u)


def softplus_inverse(w: np.ndarray) -> np.ndarray:
    """``u`` with ``softplus(u) = w`` for ``w > 0``."""
    w = np.asarray(w, float)
    return np.where(w > 30.0, w, np.log(np.expm1(np.minimum(w, 30.0))))


@dataclass(frozen=True)
class TrainingPolicy:
    """The eq. 19 softmax policy as trained on the replay (wraps a
    :class:`~service.sim.policies.BatchConvolutionalPolicy`).

    Parameters
    ----------
    inner : BatchConvolutionalPolicy
    deployed_start : bool
        On the flat prior, act as deployed: the argmax's first fixation with probability 1.
    trainable : (m,) bool, optional
        The kernel weights the gradient may move (the others keep their start value).
    positive : (m,) bool, optional
        Weights kept > 0 by training ``u`` with ``w = softplus(u)`` (the chain rule in
        :meth:`reduce_grad`): a kernel with no negative weight inside its support keeps the
        deployed first fixation at the centre (all interior cells tie on the flat prior).
        Must be > 0 at the start.
    raw : (m,) float, optional
        The trained parameters ``u`` (``w`` where not ``positive``); derived from ``inner``
        when not given.
    """

    inner: BatchConvolutionalPolicy
    deployed_start: bool = True
    trainable: np.ndarray | None = None
    positive: np.ndarray | None = None
    raw: np.ndarray | None = None
    _first: int = field(init=False, default=-1)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_first", deployed_first_fixation(self.inner.kernel) if self.deployed_start else -1)
        if self.raw is None:
            w = np.array(self.inner.params, float)
            if self.positive is not None:
                if np.any(w[self.positive] <= 0):
                    raise ValueError("positive weights must start > 0")
                w[self.positive] = softplus_inverse(w[self.positive])
            object.__setattr__(self, "raw", w)

    @property
    def params(self) -> np.ndarray:
        """(m,) the trained parameters (``u`` of the positive weights, else the weights)."""
        return self.raw

    @property
    def kernel(self) -> RadialKernel:
        return self.inner.kernel

    def with_params(self, params: np.ndarray) -> "TrainingPolicy":
        u = np.asarray(params, float)
        w = u.copy()
        if self.positive is not None:
            w[self.positive] = softplus(u[self.positive])
        return TrainingPolicy(self.inner.with_params(w), self.deployed_start, self.trainable, self.positive, u)

    def reduce_grad(self, grad_theta: np.ndarray) -> np.ndarray:
        """(m,): the tied gradient (eqs. 25-26), through ``softplus`` for positive weights,
        0 for weights that are not trainable."""
        g = self.inner.reduce_grad(grad_theta)
        if self.positive is not None:
            g = np.where(self.positive, g / (1.0 + np.exp(-self.raw)), g)  # d softplus / du = sigmoid(u)
        return g if self.trainable is None else np.where(self.trainable, g, 0.0)

    def probs(self, belief: np.ndarray) -> np.ndarray:
        """(E, N): eq. 19's softmax; rows of a flat belief one-hot at the deployed first
        fixation with ``deployed_start``."""
        p = self.inner.probs(belief)
        if self._first >= 0:
            flat = np.ptp(belief, axis=1) <= 1e-12
            if flat.any():
                p[flat] = 0.0
                p[flat, self._first] = 1.0
        return p


@dataclass(frozen=True)
class ReplayTrainOptions(EyeTrainOptions):
    """How the kernel is trained on the replay: :class:`EyeTrainOptions` (other defaults)
    and how training meets the deployment.

    Parameters
    ----------
    epochs, episodes, lr, beta, horizon, stop_on_repeat : see :class:`EyeTrainOptions`
    init_gain : float
        Start: the toolbox heuristic (Gaussian 5 x 5) at this gain (300 = the deployed one).
    deployed_start : bool
        See :class:`TrainingPolicy`.
    radius : float | None
        Train only the weights at distances <= this (cells); ``None`` trains all of them.
    positive : bool
        Keep the trained weights > 0 (see :class:`TrainingPolicy`; needs ``radius``, as
        the far field starts at 0).
    """

    epochs: int = 100
    init_gain: float = 300.0
    deployed_start: bool = True
    radius: float | None = None
    positive: bool = False


def train_replay_kernel(
    observation: MultinomialObservationModel,
    recording: Recording,
    options: ReplayTrainOptions,
    rng: np.random.Generator,
    progress: bool = True,
    snapshots: int = 0,
) -> tuple[RadialKernel, TrainResult, list[RadialKernel]]:
    """Policy gradient (eqs. 23-26), infomax reward (eq. 13), on the replayed eye.

    Parameters
    ----------
    observation : MultinomialObservationModel
    recording : Recording
        The training images' looks (never a held-out image's).
    options : ReplayTrainOptions
    rng : numpy.random.Generator
    progress : bool
    snapshots : int
        Also return the kernel after every ``snapshots`` epochs (0: none), e.g. to choose
        the number of epochs on a validation split of the training images.

    Returns
    -------
    kernel : RadialKernel
        The final weights, with provenance.
    result : TrainResult
        The learning curve of the last chunk of epochs (``returns`` of all epochs).
    history : list of RadialKernel
        The snapshots (the start first), empty without ``snapshots``.
    """
    n = observation.n
    env = ReplayEyeEnv(observation, recording, options.stop_on_repeat)
    start = RadialKernel.toolbox_heuristic(n, gain=options.init_gain)
    trainable = None
    if options.radius is not None:
        trainable = np.sqrt(distinct_sq_distances(n)) <= options.radius + 1e-9
    positive = None
    if options.positive:
        if trainable is None:
            raise ValueError("positive weights need a radius (the far field starts at 0)")
        positive = trainable
    policy = TrainingPolicy(BatchConvolutionalPolicy(start), options.deployed_start, trainable, positive)
    chunk = snapshots if snapshots > 0 else options.epochs
    history = [start] if snapshots > 0 else []
    returns, ents, seconds, done = [], [], 0.0, 0
    result = None
    while done < options.epochs:
        e = min(chunk, options.epochs - done)
        result = train(env, policy, options.policy_gradient(e), rng, progress=progress,
                       desc=f"replay kernel epochs {done}-{done + e}")
        policy = result.policy
        returns.append(result.returns)
        ents.append(result.entropy_auc)
        seconds += result.seconds
        done += e
        if snapshots > 0:
            history.append(_with_provenance(policy.kernel, options, recording, np.concatenate(returns), seconds))
    assert result is not None
    all_returns = np.concatenate(returns)
    result = dataclasses.replace(result, returns=all_returns, entropy_auc=np.concatenate(ents), seconds=seconds)
    return _with_provenance(policy.kernel, options, recording, all_returns, seconds), result, history


def _with_provenance(kernel: RadialKernel, options: ReplayTrainOptions, recording: Recording,
                     returns: np.ndarray, seconds: float) -> RadialKernel:
    return RadialKernel(
        kernel.n,
        kernel.weights,
        {
            "kind": "policy-gradient-replay",
            "reward": "infomax (eq. 13)",
            "environment": "the digital eye replayed from recorded looks of training images",
            "recording": {"images": recording.n_images, "model_version": recording.model_version},
            "stop_rule": "first repeated fixation" if options.stop_on_repeat else "none",
            "deployment": "argmax with centre tie-break; first training fixation as deployed"
            if options.deployed_start else "trained by sampling from eq. 19",
            "options": dataclasses.asdict(options),
            "epochs_done": int(len(returns)),
            "train_seconds": round(seconds, 1),
            "final_return": float(returns[-FINAL_EPOCHS:].mean()),
            "initial_return": float(returns[:FINAL_EPOCHS].mean()),
        },
    )
