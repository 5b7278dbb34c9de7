"""Fitting the multinomial observation model (Section V-C).

For every training image the eye fixates every grid point; each (image, fixation) gives a
capped count per cell, and the table ``T[face?, |dy|, |dx|, count]`` is incremented once
per (fixation, cell). The counts of one image do not depend on the fold, so per-image
increments are collected once (multi-process) and any fold's tables are their sum over the
fold's training images plus the Dirichlet prior of ones.
"""

from __future__ import annotations

import datetime as _dt
import multiprocessing as mp
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np
from tqdm import tqdm

from .. import __version__
from ..eye.belief import DEFAULT_NO_FACE_PRIOR
from ..eye.detectors import Detector, DetectorSpec
from ..eye.haar import HaarSpec
from ..eye.fovea import FoveaOptions, plan_fovea
from ..eye.foveal_view import FovealView, fixation_symbols
from ..eye.grid import GRID_SIZE
from ..eye.kernel import RadialKernel
from ..eye.model import EyeModel, tables_version
from ..eye.observation import MultinomialObservationModel
from ..eye.patch_observation import PatchObservationModel, choose_prior_strength, pooled_prior_tables
from .dataset import LabelledImage, fold_assignment, read_gray

POOL_CHUNK = 4
"""Images per task sent to a worker process of :func:`collect_stats`."""
CHECKPOINT_EVERY = 100
"""Images between two checkpoints of a long :func:`collect_stats` (so a fit can be resumed)."""


@dataclass(frozen=True)
class EyeGeometry:
    """What fixes the observations: grid, fovea and detector."""

    fovea: FoveaOptions = FoveaOptions()
    detector: DetectorSpec = HaarSpec()
    grid_size: int = GRID_SIZE
    no_face_guard: int = 0
    """Cells this close to the face are left out of the "no face" counts (see
    :meth:`~service.eye.observation.MultinomialObservationModel.increments`)."""
    observation: str = "fixation"
    """``"fixation"``: the paper's tables (eqs. 21-22); ``"patch"``: one observation per
    distinct patch (:mod:`service.eye.patch_observation`)."""

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")

    @property
    def table_scales(self) -> tuple[int, ...]:
        """The scales the patch tables are indexed by (the fovea's, within the grid)."""
        return tuple(s for s in self.fovea.scales if s <= self.grid_size) or (self.grid_size,)


def image_increments(gray: np.ndarray, face_cell: tuple[int, int], geometry: EyeGeometry, detector: Detector) -> np.ndarray:
    """One image's table increments: fixate all ``n*n`` cells.

    Parameters
    ----------
    gray : (H, W) uint8
    face_cell : (col, row)
    geometry : EyeGeometry
    detector : Detector

    Returns
    -------
    (2, n, n, K) int64, or (S, 2, n, n, K) for the patch model
    """
    h, w = gray.shape
    plan = plan_fovea(w, h, geometry.fovea, geometry.grid_size, detector.window)
    fov = geometry.fovea
    view = FovealView(gray, plan, detector, fov.count_cap, fov.confidence_bins)
    looks = view.all_patch_looks()
    if geometry.observation == "patch":
        syms = {k: view.patch_symbols(lk) for k, lk in looks.items()}
        return PatchObservationModel.increments(
            face_cell, syms, geometry.table_scales, geometry.grid_size, fov.n_symbols, geometry.no_face_guard
        )
    obs = fixation_symbols(plan, looks, fov.count_cap, fov.confidence_bins)
    return MultinomialObservationModel.increments(face_cell, obs, fov.n_symbols, geometry.no_face_guard)


class _ImageStats:
    """Picklable per-image job for the process pool; builds its detector once per chunk."""

    def __init__(self, geometry: EyeGeometry) -> None:
        self.geometry = geometry
        self._detector: Detector | None = None

    def __getstate__(self) -> dict:
        return {"geometry": self.geometry, "_detector": None}

    def __call__(self, item: LabelledImage) -> np.ndarray:
        if self._detector is None:
            cv2.setNumThreads(1)
            self._detector = self.geometry.detector.build()
        gray = read_gray(item.path)
        inc = image_increments(gray, item.cell(self.geometry.grid_size), self.geometry, self._detector)
        return inc.astype(np.uint32)


def collect_stats(
    items: list[LabelledImage],
    geometry: EyeGeometry,
    jobs: int = 1,
    progress: bool = True,
    checkpoint: Callable[[list[LabelledImage], np.ndarray], None] | None = None,
    checkpoint_every: int = CHECKPOINT_EVERY,
) -> np.ndarray:
    """Per-image increments for a list of images.

    Parameters
    ----------
    checkpoint : callable, optional
        Called as ``checkpoint(done_items, done_stats)`` every ``checkpoint_every`` images,
        so that a long fit can be resumed.

    Returns
    -------
    (m, 2, n, n, C+1) uint32
    """
    job = _ImageStats(geometry)
    bar = tqdm(total=len(items), desc="fit: fixating every cell", unit="img", disable=not progress)
    out: list[np.ndarray] = []

    def done(inc: np.ndarray) -> None:
        out.append(inc)
        bar.update()
        if checkpoint is not None and len(out) % checkpoint_every == 0:
            checkpoint(items[: len(out)], np.stack(out))

    if jobs <= 1:
        for it in items:
            done(job(it))
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(jobs) as pool:
            for inc in pool.imap(job, items, chunksize=POOL_CHUNK):
                done(inc)
    bar.close()
    if not out:
        n, c = geometry.grid_size, geometry.fovea.n_symbols
        return np.zeros((0, 2, n, n, c), np.uint32)
    return np.stack(out)


class StatsCache:
    """Per-image increments on disk, keyed by file name and geometry, so that fits can
    be resumed and extended to more images without recomputing any image."""

    def __init__(self, path: Path, geometry: EyeGeometry) -> None:
        self.path = path
        self.key = repr(geometry)
        self.rows: dict[str, np.ndarray] = {}
        if path.is_file():
            with np.load(path, allow_pickle=False) as z:
                if str(z["geometry"]) == self.key:
                    self.rows = dict(zip((str(f) for f in z["files"]), z["stats"]))

    def add(self, items: list[LabelledImage], stats: np.ndarray) -> None:
        for it, row in zip(items, stats):
            self.rows[it.name] = row

    def save(self) -> None:
        if not self.rows:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        names = sorted(self.rows)
        tmp = self.path.with_name(self.path.name + ".tmp.npz")
        np.savez_compressed(tmp, stats=np.stack([self.rows[k] for k in names]), files=np.array(names), geometry=np.array(self.key))
        tmp.replace(self.path)


TABLE_PRIORS = ("uniform", "pooled")
OBSERVATIONS = ("fixation", "patch")
"""The observation models ``fit --observation`` can fit."""
PRIOR_STRENGTHS = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0)
"""Candidate strengths of the patch model's pooled prior, chosen by cross-validation."""


def fold_tables(stats: np.ndarray, use: np.ndarray | None, prior: str) -> tuple[np.ndarray, dict]:
    """The tables of one split and what was chosen for them (for the provenance).

    The paper's (fixation) statistics get :func:`tables_from_stats`; the patch model's get
    a pooled prior whose strength is chosen by 3-fold cross-validation inside ``use``
    (:func:`~service.eye.patch_observation.choose_prior_strength`), never on held-out images.
    """
    if stats.ndim == 5:
        return tables_from_stats(stats, use, prior), {}
    use = np.ones(len(stats), bool) if use is None else use
    strength, scores = choose_prior_strength(stats, use, PRIOR_STRENGTHS)
    raw = stats[use].sum(axis=0, dtype=np.float64)
    chosen = {"prior_strength": strength, "prior_cv_loglik": {f"{a:g}": round(v, 6) for a, v in scores.items()}}
    return pooled_prior_tables(raw, strength), chosen


def tables_from_stats(stats: np.ndarray, use: np.ndarray | None = None, prior: str = "uniform") -> np.ndarray:
    """Sum the per-image increments of the images in ``use`` and add the Dirichlet prior.

    Parameters
    ----------
    stats : (m, 2, n, n, K)
    use : (m,) bool, optional
    prior : {"uniform", "pooled"}
        ``"uniform"``: ones (the paper, eqs. 21-22). ``"pooled"``: a prior of the same total
        mass ``K`` spread like the pooled symbol frequencies of all offsets (per presence),
        so a row seen rarely (a face at a far offset) falls back to the average behaviour
        instead of to uniform -- which would make a rare weak symbol look as telling as a
        strong one.

    Returns
    -------
    (2, n, n, K) float64
    """
    sel = stats if use is None else stats[use]
    raw = sel.sum(axis=0, dtype=np.float64)
    if prior == "uniform":
        return raw + 1.0
    if prior != "pooled":
        raise ValueError(f"prior must be one of {TABLE_PRIORS}, got {prior!r}")
    k = raw.shape[-1]
    pooled = raw.sum(axis=(1, 2)) + 1.0  # (2, K)
    pooled /= pooled.sum(axis=-1, keepdims=True)
    return raw + k * pooled[:, None, None, :]


def _git_revision() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


@dataclass(frozen=True)
class FitReport:
    """What a fit produced."""

    out: Path
    n_images: int
    seconds: float
    folds: int
    fold_dirs: tuple[Path, ...] = field(default=())


def build_model(
    name: str,
    tables: np.ndarray,
    geometry: EyeGeometry,
    kernel: RadialKernel,
    provenance: dict,
    no_face_prior: float,
) -> EyeModel:
    """An :class:`EyeModel` from fitted tables."""
    return EyeModel(
        name=name,
        version=tables_version(tables),
        grid_size=geometry.grid_size,
        fovea=geometry.fovea,
        detector=geometry.detector,
        observation=(
            PatchObservationModel(tables, geometry.table_scales)
            if geometry.observation == "patch" else MultinomialObservationModel(tables)
        ),
        kernel=kernel,
        no_face_prior=no_face_prior,
        provenance=provenance,
    )


def _image_stats(
    items: list[LabelledImage], geometry: EyeGeometry, stats_path: Path | None, jobs: int, progress: bool
) -> tuple[np.ndarray, int]:
    """Every item's increments, from the cache at ``stats_path`` where it has them.

    Returns
    -------
    stats : (m, 2, n, n, K) uint32
        In the order of ``items``.
    computed : int
        How many images were fixated in this run (not found in the cache).
    """
    if stats_path is None:
        return collect_stats(items, geometry, jobs=jobs, progress=progress), len(items)
    cache = StatsCache(stats_path, geometry)
    todo = [it for it in items if it.name not in cache.rows]

    def checkpoint(done: list[LabelledImage], rows: np.ndarray) -> None:
        cache.add(done, rows)
        cache.save()

    new = collect_stats(todo, geometry, jobs=jobs, progress=progress, checkpoint=checkpoint)
    cache.add(todo, new)
    cache.save()
    return np.stack([cache.rows[it.name] for it in items]), len(todo)


def _provenance(
    geometry: EyeGeometry, *, dataset: str, command: str, n_images: int, seconds: float, computed: int, jobs: int,
    table_prior: str,
) -> dict:
    """What every model of one fit records about how it was made (before its split)."""
    return {
        "dataset": dataset,
        "n_images": n_images,
        "grid": geometry.grid_size,
        "scales": list(geometry.fovea.scales),
        "detector": geometry.detector.describe(),
        "command": command,
        "code_version": f"{__version__}+{_git_revision()}",
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "fit_seconds": round(seconds, 1),
        "images_computed_in_this_run": computed,
        "jobs": jobs,
        "opencv": cv2.__version__,
        "table_prior": table_prior,
        "no_face_guard": geometry.no_face_guard,
        "observation": geometry.observation,
    }


# over 60 lines only by its numpydoc docstring (parameters, returns, raises): the code is under 40
def fit(
    items: list[LabelledImage],
    out: Path,
    geometry: EyeGeometry,
    *,
    dataset: str,
    command: str,
    kernel: RadialKernel | None = None,
    no_face_prior: float = DEFAULT_NO_FACE_PRIOR,
    folds: int = 7,
    fold_seed: int = 0,
    jobs: int = 1,
    stats_path: Path | None = None,
    progress: bool = True,
    table_prior: str = "uniform",
) -> FitReport:
    """Fit on all images and on each hold-out fold; write ``out`` and ``out/folds/fold-i``.

    The tables are the summed per-image increments plus the Dirichlet prior (eqs. 21-22).

    Parameters
    ----------
    items : list of LabelledImage
    out : Path
        Model folder to write.
    geometry : EyeGeometry
    dataset, command : str
        Recorded in the provenance.
    kernel : RadialKernel, optional
        Policy kernel to store (default: the toolbox heuristic).
    folds : int
        Number of cross-validation folds (0 = none).
    stats_path : Path, optional
        Save (or reuse, if it exists and matches) the per-image increments here.
    table_prior : {"uniform", "pooled"}
        The tables' Dirichlet prior (see :func:`tables_from_stats`).
    """
    t0 = time.perf_counter()
    stats, computed = _image_stats(items, geometry, stats_path, jobs, progress)
    seconds = time.perf_counter() - t0
    kernel = kernel or RadialKernel.toolbox_heuristic(geometry.grid_size)
    base = _provenance(geometry, dataset=dataset, command=command, n_images=len(items), seconds=seconds,
                       computed=computed, jobs=jobs, table_prior=table_prior)
    tables, chosen = fold_tables(stats, None, table_prior)
    model = build_model(out.name, tables, geometry, kernel, {**base, **chosen, "split": "all"}, no_face_prior)
    model.save(out)
    fold_dirs: list[Path] = []
    if folds:
        assign = fold_assignment(len(items), folds, fold_seed)
        for f in range(folds):
            held = assign == f
            prov = {
                **base,
                "split": f"fold {f} of {folds} held out (seed {fold_seed})",
                "n_images": int((~held).sum()),
                "held_out": [it.name for it, h in zip(items, held) if h],
            }
            fdir = out / "folds" / f"fold-{f}"
            tables, chosen = fold_tables(stats, ~held, table_prior)
            build_model(f"{out.name}-fold{f}", tables, geometry, kernel, {**prov, **chosen}, no_face_prior).save(fdir)
            fold_dirs.append(fdir)
    return FitReport(out, len(items), seconds, folds, tuple(fold_dirs))
