"""The deployed search replayed from a recording (issue 10, item 3).

:func:`replay_search` runs the same steps as the real search's first round
(:meth:`service.eye.search._Search.fixate_until_stop` with the paper's per-fixation model)
on the symbols :mod:`service.train.recorder` stored, so kernels can be compared exactly and
cheaply on the same recorded looks; :func:`evaluate_replay` does it for every recorded image.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..eye.belief import Belief
from ..eye.grid import cell_distance
from ..eye.calibration import PLACE_RADIUS
from ..eye.kernel import RadialKernel
from ..eye.observation import MultinomialObservationModel
from ..eye.policies import make_policy
from ..eye.results import SearchOptions
from .recorder import Recording

HIT_RADIUS = PLACE_RADIUS
"""A MAP cell within this many cells of the label is a hit (as in ``evaluate``)."""


@dataclass(frozen=True)
class ReplayOutcome:
    """One replayed search.

    Attributes
    ----------
    map_cell : (col, row)
    fixations : tuple of (col, row)
        The cells fixated (observed), in order.
    grid_error : float
        Distance in cells from the MAP cell to the labelled face's cell.
    no_face_probability : float
    entropy : float
        Entropy (nats) of the final face distribution, the belief the policy and the
        training reward see (``-R`` of eq. 13 on the frozen belief).
    """

    map_cell: tuple[int, int]
    fixations: tuple[tuple[int, int], ...]
    grid_error: float
    no_face_probability: float
    entropy: float = float("nan")


def replay_search(
    symbols: np.ndarray,
    target: int,
    observation: MultinomialObservationModel,
    kernel: RadialKernel,
    options: SearchOptions = SearchOptions(),
    no_face_prior: float = 0.5,
    rng: np.random.Generator | None = None,
) -> ReplayOutcome:
    """The deployed search's first round on a recorded image (the paper's per-fixation model).

    The same steps as :meth:`service.eye.search._Search.fixate_until_stop` with the paper's
    model: the policy chooses on the face distribution, a repeated fixation ends the round
    (``stop_on_repeat``), else the fixation's recorded symbols update the belief; then the
    confidence and the fixation cap. No deadline (time is not replayed).

    Parameters
    ----------
    symbols : (N, N) uint8
        One image's recording: ``symbols[k, j]``.
    target : int
        The labelled face's cell (row-major).
    observation : MultinomialObservationModel
    kernel : RadialKernel
    options : SearchOptions
        ``policy``, ``sample``, ``stop_on_repeat``, ``inhibit_return``, ``confidence``,
        ``max_fixations`` are replayed.
    no_face_prior : float
    rng : numpy.random.Generator, optional
        For sampled policies (default: seeded by ``options.seed``).

    Returns
    -------
    ReplayOutcome
    """
    if observation.kind != "fixation":
        raise ValueError("the replay records the paper's per-fixation symbols")
    n = observation.n
    rng = np.random.default_rng(options.seed) if rng is None else rng
    policy = make_policy(options.policy, kernel, options.sample)
    belief = Belief(n, no_face_prior)
    visited: set[tuple[int, int]] = set()
    seen = np.zeros((n, n), bool)
    trace: list[tuple[int, int]] = []
    for _ in range(options.max_fixations):
        cell = policy.choose(belief.face_distribution(), rng, seen if options.inhibit_return else None)
        if options.stop_on_repeat and cell in visited:
            break
        visited.add(cell)
        seen[cell[1], cell[0]] = True
        counts = symbols[cell[1] * n + cell[0]].reshape(n, n).astype(np.int64)
        belief.update(observation.evidence(cell, counts, []))
        trace.append(cell)
        if options.confidence is not None and belief.max_probability() >= options.confidence:
            break
    cell = belief.map_cell()
    truth = divmod(int(target), n)[::-1]
    b = belief.face_distribution()
    entropy = float(-np.sum(b[b > 0] * np.log(b[b > 0])))
    return ReplayOutcome(cell, tuple(trace), cell_distance(cell, truth), belief.no_face_probability, entropy)


def evaluate_replay(
    recording: Recording,
    observation: MultinomialObservationModel,
    kernel: RadialKernel,
    options: SearchOptions = SearchOptions(),
    seeds: tuple[int, ...] = (0,),
    no_face_prior: float = 0.5,
) -> dict[str, Any]:
    """Replay the deployed search with ``kernel`` on every recorded image.

    With a sampled policy (``options.sample``) each image is searched once per seed and
    the summary averages over all of them; an argmax policy needs one seed.

    Returns
    -------
    dict
        ``n``, ``mean_grid_error``, ``hit_rate``, ``mean_fixations``, ``mean_final_entropy``
        (nats, of the face distribution after the search), ``first_fixation``
        (the most common first fixation), and the per-image ``errors`` and ``fixations``
        (``(seeds, M)`` lists).
    """
    errors = np.zeros((len(seeds), recording.n_images))
    fix = np.zeros_like(errors)
    ent = np.zeros_like(errors)
    firsts: dict[tuple[int, int], int] = {}
    for si, seed in enumerate(seeds):
        rng = np.random.default_rng(seed)
        for m in range(recording.n_images):
            out = replay_search(recording.symbols[m], int(recording.targets[m]), observation, kernel, options,
                                no_face_prior, rng)
            errors[si, m] = out.grid_error
            fix[si, m] = len(out.fixations)
            ent[si, m] = out.entropy
            if out.fixations:
                firsts[out.fixations[0]] = firsts.get(out.fixations[0], 0) + 1
    first = max(firsts, key=firsts.get) if firsts else None
    return {
        "n": int(recording.n_images),
        "seeds": list(seeds),
        "mean_grid_error": float(errors.mean()),
        "hit_rate": float((errors <= HIT_RADIUS).mean()),
        "mean_fixations": float(fix.mean()),
        "mean_final_entropy": float(ent.mean()),
        "first_fixation": list(first) if first else None,
        "first_fixation_share": float(firsts[first] / errors.size) if first else 0.0,
        "errors": errors.tolist(),
        "fixations": fix.astype(int).tolist(),
    }
