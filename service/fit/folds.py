"""Which fitted model answers for which image: the hold-out folds ``digital-eye fit`` writes.

A fit with ``--folds k`` writes ``MODEL/folds/fold-i`` for ``i < k``, each fitted without
the images in its provenance's ``held_out`` list (Section V-E: 7 groups of 500).
Cross-validation answers every image with the model of the fold that held it out.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ..engine.backend import Backend
from ..eye.kernel import RadialKernel
from ..eye.model import EyeModel
from .dataset import DatasetError, LabelledImage

TOOLBOX_KERNEL = "toolbox"
"""The kernel name that means the toolbox heuristic instead of a stored ``kernel-NAME.npz``."""


def with_kernel(model: EyeModel, folder: Path, kernel: str | None) -> EyeModel:
    """The model with another policy kernel.

    Parameters
    ----------
    model : EyeModel
    folder : Path
        The model's folder, where ``kernel-NAME.npz`` files are stored.
    kernel : str, optional
        ``None``: the model's own kernel; ``"toolbox"``: the toolbox heuristic; ``NAME``:
        ``folder/kernel-NAME.npz``.
    """
    if kernel is None:
        return model
    if kernel == TOOLBOX_KERNEL:
        return model.with_kernel(RadialKernel.toolbox_heuristic(model.grid_size))
    return model.with_kernel(RadialKernel.load(folder / f"kernel-{kernel}.npz"))


def fold_folder(model_dir: Path, fold: int) -> Path:
    """``model_dir/folds/fold-{fold}``."""
    return model_dir / "folds" / f"fold-{fold}"


def model_folders(model_dir: Path, folds: int) -> list[Path]:
    """The model's folder and its ``folds`` fold models' folders, in that order."""
    return [model_dir] + [fold_folder(model_dir, f) for f in range(folds)]


def update_models(model_dir: Path, folds: int, change: Callable[[EyeModel], EyeModel]) -> list[Path]:
    """Load the model and each of its fold models, save ``change(model)`` in its place;
    returns the folders written."""
    folders = model_folders(model_dir, folds)
    for folder in folders:
        change(EyeModel.load(folder)).save(folder)
    return folders


def fold_models(
    model_dir: Path, items: list[LabelledImage], folds: int, kernel: str | None = None
) -> tuple[list[EyeModel], dict[str, int]]:
    """Load the ``folds`` fold models of ``model_dir`` and map every item to the fold that held it out.

    Returns
    -------
    models : list of EyeModel
        ``models[f]`` is ``model_dir/folds/fold-f`` (with ``kernel``, see :func:`with_kernel`).
    fold_of : dict
        Image file name -> the fold whose ``held_out`` list has it.

    Raises
    ------
    DatasetError
        If no item is in any fold (the folds were fitted on another dataset).
    """
    models = []
    fold_of: dict[str, int] = {}
    for f in range(folds):
        fdir = fold_folder(model_dir, f)
        m = with_kernel(EyeModel.load(fdir), fdir, kernel)
        models.append(m)
        for name in held_out_names(m):
            fold_of[name] = f
    if not any(it.name in fold_of for it in items):
        raise DatasetError(
            f"no image of this dataset is in a fold of {model_dir}; "
            "fit the folds on this dataset first (digital-eye fit --folds 7)"
        )
    return models, fold_of


def held_out_names(model: EyeModel) -> set[str]:
    """The image names a fold model was fitted without (its provenance's ``held_out``)."""
    return set(model.provenance.get("held_out", []))


def seeded_subset(items: list[LabelledImage], limit: int | None, seed: int) -> list[LabelledImage]:
    """A seeded random ``limit`` of the items, in their original order (all if ``None``)."""
    if limit is None or limit >= len(items):
        return items
    keep = np.sort(np.random.default_rng(seed).permutation(len(items))[:limit])
    return [items[i] for i in keep]


def seeded_order(items: list[LabelledImage], limit: int | None, seed: int) -> list[LabelledImage]:
    """The items in a seeded random order, the first ``limit`` of them (all if ``None``).

    ``fit`` and ``sweep`` use this order, so an interrupted fit (resumed from its statistics
    cache) and a ``--limit N`` fit both hold a random sample of the dataset.
    """
    order = np.random.default_rng(seed).permutation(len(items))
    return [items[i] for i in order[:limit]]


def backend_lookup(
    model_dir: Path, items: list[LabelledImage], folds: int, kernel: str | None = None, decode_reduced: bool = True
) -> tuple[Callable[[int], Backend], Backend, list[LabelledImage]]:
    """Which backend (model and detectors, the engine's front door) answers for each item:
    with ``folds``, the one of the fold model that held it out (``decode_reduced``: see
    :class:`~service.engine.backend.Backend`).

    Returns
    -------
    backend_for : callable
        ``backend_for(i)`` is the backend for ``kept[i]``.
    base : Backend
        One of the backends (for the detector and geometry they share).
    kept : list of LabelledImage
        The items a model can answer for without having been fitted on them (all of
        ``items`` without folds; with folds, those in some fold's held-out list).
    """
    if not folds:
        base = Backend(with_kernel(EyeModel.load(model_dir), model_dir, kernel), decode_reduced=decode_reduced)
        return (lambda i: base), base, items
    models, fold_of = fold_models(model_dir, items, folds, kernel)
    backends = [Backend(m, decode_reduced=decode_reduced) for m in models]
    kept = [it for it in items if it.name in fold_of]
    idx = [fold_of[it.name] for it in kept]
    return (lambda i: backends[idx[i]]), backends[0], kept
