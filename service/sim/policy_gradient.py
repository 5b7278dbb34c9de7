"""Policy gradient for logistic fixation policies (Section IV-A, Appendix eqs. 23-26).

The algorithm of Section IV-A (Baxter & Bartlett's OLPOMDP/GPOMDP) keeps an eligibility
trace per episode and accumulates reward-weighted traces::

    z_0 = 0
    z_{t+1} = beta z_t + grad_theta log p(a_t | b_t, theta)          (trace)
    Delta  += r_{t+1} z_{t+1}                                        (gradient estimate)

(The paper prints ``z <- z + beta grad``; with ``beta`` described as the bias-variance
trade-off we use the standard form above, in which ``beta`` discounts the trace.) We take
the Appendix's single-observation assumption, so ``grad p(b_{t+1}|b_t) / p(b_{t+1}|b_t)``
is the score of the action actually taken, ``grad log p(a_t | b_t)``; for the softmax of
eq. 19 (eqs. 25-26 divided by ``p``)::

    d log p(A = k | b) / d theta[j, i] = (delta_jk - p_j) b_i

As ``theta`` only changes between epochs ("gradients were pooled across 150 episodes per
epoch"), the per-step trace updates sum in closed form: ``sum_t r_{t+1} z_{t+1} =
sum_s g_s G_s`` with the beta-discounted reward-to-go ``G_s = sum_{t >= s} beta^(t-s)
r_{t+1}``. An epoch's whole gradient is therefore one matrix product
``(U * G)^T B`` over all (episode, step) pairs, ``U = onehot(a) - p``, ``B`` the beliefs --
exactly the trace algorithm, only vectorised. Options (all documented on
:class:`TrainOptions`): a per-step baseline (mean reward-to-go over the epoch's episodes,
a standard variance reduction that does not change the expected gradient to first order),
gradient pooling by sum or mean, and 1/(1 + epoch/tau) annealing of the learning rate.

Rewards: infomax ``R_t = sum_j b_j log b_j`` (eq. 13, ``w_t = 1``) and fixate-target
``R_t = B^k`` for the fixated k (Section IV-F), both of the posterior after the fixation.
The trainer only needs the generic batched environment of :mod:`.ipomdp`;
:func:`train_logistic_policy` starts the Section IV experiments' runs from zeros on the
Gaussian I-POMDP.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
from tqdm.auto import tqdm

from .fpoc import FPOC, fpoc_params
from .ipomdp import GaussianIPOMDP, SearchEnv
from .policies import (
    LOG_FLOOR,
    BatchConvolutionalPolicy,
    LogisticPolicy,
    sample_categorical,
)

RewardFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``reward(belief_after (E, N), actions (E,)) -> (E,)``."""


def infomax_reward(belief: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Eq. 13 with ``w_t = 1``: ``R = sum_j b_j log b_j`` (minus the entropy), (E,)."""
    return np.sum(belief * np.log(np.maximum(belief, LOG_FLOOR)), axis=1)


def fixate_target_reward(belief: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Section IV-F: ``R = B^k`` with ``k`` the fixation -- P(looking at the target), (E,)."""
    return belief[np.arange(belief.shape[0]), actions]


REWARDS: dict[str, RewardFn] = {"infomax": infomax_reward, "fixate-target": fixate_target_reward}


def grad_log_policy(probs: np.ndarray, belief: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Score of eq. 19: ``d log p(A = a | b) / d theta`` per episode (eqs. 25-26 over p).

    Parameters
    ----------
    probs : (E, N) float
        ``p(A = j | b)`` for every j.
    belief : (E, N) float
        The belief ``b`` (= ``phi(b)``).
    actions : (E,) int
        The actions taken.

    Returns
    -------
    (E, N, N) float64
        ``[e, j, i] = (delta(j, a_e) - p_ej) b_ei``.
    """
    u = -np.asarray(probs, float).copy()
    u[np.arange(u.shape[0]), actions] += 1.0
    return u[:, :, None] * np.asarray(belief, float)[:, None, :]


def discounted_to_go(rewards: np.ndarray, beta: float) -> np.ndarray:
    """(T, E): ``G_s = sum_{t >= s} beta^(t-s) r_t`` for rewards (T, E) -- the trace sum."""
    out = np.empty_like(rewards)
    acc = np.zeros(rewards.shape[1:])
    for t in range(rewards.shape[0] - 1, -1, -1):
        acc = rewards[t] + beta * acc
        out[t] = acc
    return out


@dataclass(frozen=True)
class TrainOptions:
    """Options of :func:`train` (defaults: the paper's Section IV-D plus our additions).

    Parameters
    ----------
    epochs : int
        Parameter updates.
    episodes : int
        Episodes per epoch whose gradients are pooled (150 in the paper).
    beta : float
        Eligibility-trace discount (0.75 in the paper).
    lr : float
        Learning rate ``gamma`` (0.02 in the paper).
    anneal : float | None
        If set, ``gamma_epoch = lr / (1 + epoch / anneal)``.
    horizon : int | None
        Fixations per episode; ``None`` means ``T = N`` (the paper).
    reward : str
        'infomax' (eq. 13) or 'fixate-target'.
    baseline : bool
        Subtract, at every step, the epoch's mean reward-to-go from each episode's.
    pool : str
        'sum' (gradients of the epoch's episodes added) or 'mean' (averaged).
    stop_entropy : float | None
        Infomax reward only: end the epoch's episodes early once *every* belief has entropy
        below this many nats (each remaining step would then add a reward above
        ``-stop_entropy``, i.e. essentially 0 -- "the reward went to 0 long before T").
        A pure speed-up; ``None`` always runs the full horizon.
    """

    epochs: int = 300
    episodes: int = 150
    beta: float = 0.75
    lr: float = 0.02
    anneal: float | None = None
    horizon: int | None = None
    reward: str = "infomax"
    baseline: bool = True
    pool: str = "sum"
    stop_entropy: float | None = 1e-3


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` returns.

    Attributes
    ----------
    policy : object
        The trained policy (same type as the one passed in).
    returns : (epochs,) float64
        Mean over the epoch's episodes of the undiscounted return ``sum_t R_t``.
    entropy_auc : (epochs,) float64
        Mean over episodes of ``sum_t H(B_t)`` in nats -- for infomax, ``-returns``.
    seconds : float
        Wall time of training.
    options : TrainOptions
    """

    policy: object
    returns: np.ndarray
    entropy_auc: np.ndarray
    seconds: float
    options: TrainOptions = field(default_factory=TrainOptions)


def run_epoch(env: SearchEnv, policy, options: TrainOptions, rng: np.random.Generator):
    """Simulate one epoch and return ``(grad_params, mean_return, mean_entropy_auc)``."""
    E = options.episodes
    T = options.horizon or env.N
    reward_fn = REWARDS[options.reward]
    b = env.reset(E, rng)
    Bs = np.empty((T, E, env.N))
    Us = np.empty((T, E, env.N))
    Rs = np.empty((T, E))
    H = np.zeros(E)
    stop = options.stop_entropy if reward_fn is infomax_reward else None
    for t in range(T):
        p = policy.probs(b)
        a = sample_categorical(p, rng)
        Bs[t] = b
        p[np.arange(E), a] -= 1.0
        Us[t] = -p  # onehot(a) - p
        b, _ = env.step(a, rng)
        Rs[t] = reward_fn(b, a)
        H -= Rs[t] if reward_fn is infomax_reward else infomax_reward(b, a)
        if stop is not None and Rs[t].min() > -stop:
            T = t + 1
            Bs, Us, Rs = Bs[:T], Us[:T], Rs[:T]
            break
    G = discounted_to_go(Rs, options.beta)
    if options.baseline:
        G = G - G.mean(axis=1, keepdims=True)
    Us *= G[:, :, None]
    grad_theta = Us.reshape(-1, env.N).T @ Bs.reshape(-1, env.N)
    if options.pool == "mean":
        grad_theta /= E
    elif options.pool != "sum":
        raise ValueError(f"pool must be 'sum' or 'mean', got {options.pool!r}")
    return policy.reduce_grad(grad_theta), float(Rs.sum(axis=0).mean()), float(H.mean())


def train(
    env: SearchEnv,
    policy,
    options: TrainOptions,
    rng: np.random.Generator,
    progress: bool = True,
    desc: str = "policy gradient",
) -> TrainResult:
    """Learn ``policy``'s parameters by policy gradient (Section IV-A).

    Parameters
    ----------
    env : SearchEnv
        Batched environment (``reset``/``step``, ``n``, ``N``).
    policy : LogisticPolicy | BatchConvolutionalPolicy
        Starting point; anything with ``probs``, ``params``, ``with_params``, ``reduce_grad``.
    options : TrainOptions
    rng : numpy.random.Generator
        The only source of randomness.
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    TrainResult
    """
    if options.reward not in REWARDS:
        raise ValueError(f"reward must be one of {sorted(REWARDS)}, got {options.reward!r}")
    t0 = time.perf_counter()
    params = np.array(policy.params, float)
    returns = np.empty(options.epochs)
    ent = np.empty(options.epochs)
    bar = tqdm(range(options.epochs), desc=desc, disable=not progress, leave=False)
    for epoch in bar:
        grad, returns[epoch], ent[epoch] = run_epoch(env, policy, options, rng)
        lr = options.lr if options.anneal is None else options.lr / (1.0 + epoch / options.anneal)
        params = params + lr * grad
        policy = policy.with_params(params)
        if progress and epoch % 10 == 0:
            bar.set_postfix(ret=f"{returns[epoch]:.3f}")
    return TrainResult(policy, returns, ent, time.perf_counter() - t0, options)


def train_logistic_policy(
    n: int,
    fpoc: FPOC,
    options: TrainOptions,
    seed: int,
    progress: bool = True,
    full: bool = False,
) -> TrainResult:
    """Train the tied convolutional (or, with ``full``, the full-theta) eq. 19 policy from zeros.

    Parameters
    ----------
    n : int
        Grid side of the :class:`~.ipomdp.GaussianIPOMDP`.
    fpoc : FPOC
    options : TrainOptions
    seed : int
        Seeds the trainer's only generator.
    progress : bool
    full : bool
        Train a :class:`~.policies.LogisticPolicy` (``n**4`` parameters) instead of a
        :class:`~.policies.BatchConvolutionalPolicy`.

    Returns
    -------
    TrainResult
        The trained policy (its kernel carries the run's provenance) and learning curves.
    """
    env = GaussianIPOMDP(n, fpoc)
    provenance = {
        "kind": "policy-gradient",
        "n": n,
        "fpoc": fpoc_params(fpoc),
        "train": asdict(options),
        "seed": seed,
    }
    policy = LogisticPolicy.zeros(n) if full else BatchConvolutionalPolicy.zeros(n, provenance)
    return train(env, policy, options, np.random.default_rng(seed), progress,
                 desc=f"train {n}x{n} {fpoc.name} {options.reward} seed {seed}")
