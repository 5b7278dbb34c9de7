"""Scoring a policy on the I-POMDP, and reading learning curves (Section IV-D).

After ``t`` fixations a trial is correct when the belief's argmax is the target ("% correct
on the N-AFC task"); before any fixation the belief is uniform and the score is chance,
``1/N``. "Fixations to reach 90 %" interpolates the % correct curve linearly between
consecutive fixation counts (:func:`fixations_to_reach`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from .ipomdp import SearchEnv
from .policies import BatchPolicy

TARGET_CORRECT = 0.9
"""The % correct (as a fraction) whose fixation count is Table I's score: 90 %."""
EVAL_BATCH = 4900
"""Trials simulated at once by :func:`evaluate_policy` (one 7 x 7 evaluation, 49 x 100)."""


def fixations_to_reach(curve: np.ndarray, level: float = TARGET_CORRECT) -> float | None:
    """Fixations at which ``curve`` first reaches ``level``, linearly interpolated.

    Parameters
    ----------
    curve : (T + 1,) float
        % correct (as a fraction) after 0, 1, ..., T fixations.
    level : float

    Returns
    -------
    float or None
        ``t - 1 + (level - c[t-1]) / (c[t] - c[t-1])`` for the first ``t`` with
        ``c[t] >= level``; ``None`` if the curve never gets there.
    """
    c = np.asarray(curve, float)
    hit = np.flatnonzero(c >= level)
    if hit.size == 0:
        return None
    t = int(hit[0])
    if t == 0:
        return 0.0
    return float(t - 1 + (level - c[t - 1]) / (c[t] - c[t - 1]))


@dataclass(frozen=True)
class PolicyEvaluation:
    """% correct after 0..T fixations for one policy.

    Attributes
    ----------
    curve : (T + 1,) float64
    fixations_to_90 : float | None
    trials : int
    seconds : float
    """

    curve: np.ndarray
    fixations_to_90: float | None
    trials: int
    seconds: float


def evaluate_policy(
    env: SearchEnv,
    policy: BatchPolicy,
    repeats: int,
    fixations: int,
    rng: np.random.Generator,
    batch: int = EVAL_BATCH,
    progress: bool = True,
) -> PolicyEvaluation:
    """Run every location as the target ``repeats`` times for ``fixations`` fixations.

    Parameters
    ----------
    env : SearchEnv
    policy : BatchPolicy
    repeats : int
        Trials per target location (100 in the paper: 4,900 on 7 x 7, 12,100 on 11 x 11).
    fixations : int
        Fixations per trial, T.
    rng : numpy.random.Generator
    batch : int
        Trials simulated at once.

    Returns
    -------
    PolicyEvaluation
    """
    t0 = time.perf_counter()
    targets = np.repeat(np.arange(env.N), repeats)
    hits = np.zeros(fixations + 1)
    hits[0] = len(targets) / env.N
    bar = tqdm(total=len(targets) * fixations, desc=getattr(policy, "name", "eval"),
               disable=not progress, leave=False)
    for lo in range(0, len(targets), batch):
        tg = targets[lo : lo + batch]
        b = env.reset(len(tg), rng, tg)
        for t in range(1, fixations + 1):
            b, _ = env.step(policy.act(b, rng), rng)
            hits[t] += np.count_nonzero(b.argmax(axis=1) == tg)
            bar.update(len(tg))
    bar.close()
    curve = hits / len(targets)
    return PolicyEvaluation(curve, fixations_to_reach(curve), len(targets), time.perf_counter() - t0)


def moving_average(x: np.ndarray, w: int) -> np.ndarray:
    """(len(x),): the trailing ``w``-point mean of ``x``; the first ``w - 1`` entries are NaN."""
    w = max(1, min(w, len(x)))
    c = np.cumsum(np.concatenate([[0.0], x]))
    out = (c[w:] - c[:-w]) / w
    return np.concatenate([np.full(w - 1, np.nan), out])


def epochs_to_fraction(returns: np.ndarray, start: float, goal: float, frac: float, w: int) -> int | None:
    """First epoch whose ``w``-epoch moving average covers ``frac`` of ``start -> goal``."""
    s = moving_average(returns, w)
    thr = start + frac * (goal - start)
    hit = np.flatnonzero(s >= thr)
    return int(hit[0]) if hit.size else None
