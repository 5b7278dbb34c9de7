"""Fig. 15: the speed-accuracy trade-off as the detector's scaleFactor changes.

For every scaleFactor the observation tables are refitted on the same images (Section V-C;
the per-image statistics are cached per scaleFactor) and both methods are evaluated by
k-fold cross-validation: each image is answered by the model fitted without its fold.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..eye.belief import DEFAULT_NO_FACE_PRIOR
from ..eye.haar import HaarSpec
from ..engine.backend import Backend
from ..eye.fovea import FoveaOptions
from ..eye.kernel import RadialKernel
from ..eye.results import SearchOptions
from .dataset import LabelledImage, fold_assignment
from .evaluate import evaluate_items, report
from .fitting import (
    EyeGeometry,
    StatsCache,
    build_model,
    collect_stats,
    tables_from_stats,
)


@dataclass(frozen=True)
class SweepOptions:
    """How the sweep refits and cross-validates.

    Attributes
    ----------
    scale_factors : tuple of float
        The detector scaleFactors to sweep.
    folds : int
        Cross-validation folds (images assigned by :func:`~.dataset.fold_assignment`).
    seed : int
        Seed of the fold assignment.
    restrict_sizes : bool
        :attr:`~service.eye.fovea.FoveaOptions.restrict_sizes` of every refitted model.
    jobs : int
        Worker processes for the statistics.
    stats_dir : Path
        Where the per-scaleFactor statistics are cached.
    """

    scale_factors: tuple[float, ...]
    folds: int = 7
    seed: int = 0
    restrict_sizes: bool = False
    jobs: int = 1
    stats_dir: Path = Path("cache")


def stats_cache_path(options: SweepOptions, scale_factor: float) -> Path:
    """``STATS_DIR/sf1.2.stats.npz`` (``sf1.2-restrict.stats.npz`` with ``restrict_sizes``)."""
    suffix = "-restrict" if options.restrict_sizes else ""
    return options.stats_dir / f"sf{scale_factor:.1f}{suffix}.stats.npz"


def scale_factor_point(
    items: list[LabelledImage], scale_factor: float, options: SweepOptions, search: SearchOptions
) -> dict:
    """Refit at one scaleFactor and cross-validate both methods.

    Returns
    -------
    dict
        ``{"scale_factor", "mipomdp": summary, "full": summary, "speedup"}`` (summaries of
        :func:`~.evaluate.report`).
    """
    assign = fold_assignment(len(items), options.folds, options.seed)
    geometry = EyeGeometry(fovea=FoveaOptions(restrict_sizes=options.restrict_sizes), detector=HaarSpec(scale_factor=scale_factor))
    cache = StatsCache(stats_cache_path(options, scale_factor), geometry)
    todo = [it for it in items if it.name not in cache.rows]
    if todo:
        cache.add(todo, collect_stats(todo, geometry, jobs=options.jobs))
        cache.save()
    stats = np.stack([cache.rows[it.name] for it in items])
    kernel = RadialKernel.toolbox_heuristic(geometry.grid_size)
    backends = [
        Backend(build_model(f"sf{scale_factor}-fold{f}", tables_from_stats(stats, assign != f), geometry, kernel, {}, DEFAULT_NO_FACE_PRIOR))
        for f in range(options.folds)
    ]
    outcomes = evaluate_items(items, lambda i: backends[assign[i]], search, desc=f"scaleFactor {scale_factor:.1f}")
    rep = report(outcomes)
    return {"scale_factor": scale_factor, **rep["methods"], "speedup": rep["speedup"]}


def sweep_scale_factors(
    items: list[LabelledImage],
    options: SweepOptions,
    search: SearchOptions,
    on_point: Callable[[dict], None] | None = None,
) -> list[dict]:
    """:func:`scale_factor_point` for every scaleFactor of ``options``, in order.

    Parameters
    ----------
    on_point : callable, optional
        Called with each point as soon as it is measured (the command prints it).
    """
    points = []
    for sf in options.scale_factors:
        point = scale_factor_point(items, sf, options, search)
        points.append(point)
        if on_point is not None:
            on_point(point)
    return points
