"""Recording the digital eye's real looks, for a replay environment (issue 10, item 3).

For every image the recorder runs the model's real fovea and detector once per distinct
patch (:meth:`~service.eye.foveal_view.FovealView.all_patch_looks`: the clamped patches
that repeat across fixations are computed once) and stores, for every one of the ``n*n``
fixations, the per-cell symbols the search's belief update reads at that fixation
(:func:`~service.eye.foveal_view.fixation_symbols`, the paper's per-fixation observation,
eqs. 21-22). The image is decoded as the service decodes it for a foveated search
(:meth:`~service.engine.backend.Backend.decode`, possibly a JPEG reduction), so a search
replayed from a recording sees exactly the symbols the real search sees.

A recording is an ``.npz``::

    symbols  (M, n*n, n*n) uint8   [image, fixation k (row-major), cell j (row-major)]
    targets  (M,) int64            the labelled face's cell (row-major)
    names    (M,) str              image file names
    sizes    (M, 2) int64          (width, height)
    model    ()  str               the model folder's version, so a replay can check it
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..engine.backend import Backend, SearchRequest
from ..eye.detectors import Detector
from ..eye.foveal_view import FovealView, fixation_symbols
from ..eye.fovea import FoveaPlan
from ..eye.images import ReducedImage
from ..eye.model import EyeModel

MAX_SYMBOL = 255
"""Symbols are stored as uint8; the count alphabet (``C_max + 1 = 10``) is far below."""


@dataclass(frozen=True)
class Recording:
    """Recorded looks of ``M`` images.

    Attributes
    ----------
    symbols : (M, N, N) uint8
        ``symbols[m, k, j]``: the symbol of cell ``j`` when image ``m`` is fixated at ``k``
        (``N = n*n``, both row-major).
    targets : (M,) int64
        The labelled face's cell of each image (row-major).
    names : tuple of str
    sizes : (M, 2) int64
        ``(width, height)`` of each image (full resolution).
    model_version : str
        The :attr:`~service.eye.model.EyeModel.version` the looks were recorded with.
    """

    symbols: np.ndarray
    targets: np.ndarray
    names: tuple[str, ...]
    sizes: np.ndarray
    model_version: str = ""

    def __post_init__(self) -> None:
        s = np.asarray(self.symbols)
        if s.ndim != 3 or s.shape[1] != s.shape[2]:
            raise ValueError(f"symbols must be (M, N, N), got {s.shape}")
        if len(self.targets) != s.shape[0] or len(self.names) != s.shape[0]:
            raise ValueError("symbols, targets and names disagree on the number of images")

    @property
    def n_images(self) -> int:
        return int(self.symbols.shape[0])

    @property
    def n(self) -> int:
        """Grid side."""
        return int(round(np.sqrt(self.symbols.shape[1])))

    def subset(self, index: np.ndarray) -> "Recording":
        """The recordings of the images ``index`` (ints or a bool mask)."""
        idx = np.flatnonzero(index) if np.asarray(index).dtype == bool else np.asarray(index, np.int64)
        return Recording(self.symbols[idx], self.targets[idx], tuple(self.names[i] for i in idx),
                         self.sizes[idx], self.model_version)

    def save(self, path: str | Path) -> None:
        """Write a compressed ``.npz`` (the symbols are mostly zeros)."""
        np.savez_compressed(
            Path(path), symbols=self.symbols, targets=self.targets, names=np.array(self.names),
            sizes=self.sizes, model=np.array(self.model_version),
        )

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        with np.load(Path(path), allow_pickle=False) as z:
            return cls(z["symbols"], z["targets"].astype(np.int64), tuple(str(x) for x in z["names"]),
                       z["sizes"].astype(np.int64), str(z["model"]))

    @classmethod
    def concatenate(cls, parts: list["Recording"]) -> "Recording":
        if not parts:
            raise ValueError("nothing to concatenate")
        return cls(np.concatenate([p.symbols for p in parts]), np.concatenate([p.targets for p in parts]),
                   tuple(n for p in parts for n in p.names), np.concatenate([p.sizes for p in parts]),
                   parts[0].model_version)


def record_image(
    image: np.ndarray | ReducedImage, plan: FoveaPlan, detector: Detector, count_cap: int,
    confidence_bins: tuple[float, ...] = (),
) -> np.ndarray:
    """Every fixation's symbols on one image, each distinct patch detected once.

    Parameters
    ----------
    image : (H, W) uint8 or ReducedImage
        What the search would look at.
    plan : FoveaPlan
    detector : Detector
    count_cap : int
    confidence_bins : tuple of float

    Returns
    -------
    (N, N) uint8
        ``out[k, j]``: cell ``j``'s symbol at fixation ``k`` (both row-major).
    """
    view = FovealView(image, plan, detector, count_cap, confidence_bins)
    looks = view.all_patch_looks()
    obs = fixation_symbols(plan, looks, count_cap, confidence_bins)
    if obs.max(initial=0) > MAX_SYMBOL:
        raise ValueError("symbols do not fit in uint8")
    n = plan.grid.n
    return obs.reshape(n * n, n * n).astype(np.uint8)


def record_items(items: list, backend: Backend, progress: bool = True, desc: str = "record looks") -> Recording:
    """Record the looks of labelled images (:class:`~service.fit.dataset.LabelledImage`)
    as the default foveated search would see them through ``backend``.

    Returns
    -------
    Recording
    """
    model: EyeModel = backend.model
    request = SearchRequest()
    detector = backend.detectors.get(None)
    n = model.grid_size
    rows, targets, sizes = [], [], []
    for it in tqdm(items, desc=desc, unit="img", disable=not progress):
        decoded = backend.decode(it.path.read_bytes(), request)
        pixels = decoded.reduced if decoded.reduction > 1 else decoded.gray
        plan = backend.plan(decoded.width, decoded.height, detector.window)
        rows.append(record_image(pixels, plan, detector, model.fovea.count_cap, model.fovea.confidence_bins))
        col, row = it.cell(n)
        targets.append(row * n + col)
        sizes.append((decoded.width, decoded.height))
    return Recording(np.stack(rows) if rows else np.zeros((0, n * n, n * n), np.uint8), np.array(targets, np.int64),
                     tuple(it.name for it in items), np.array(sizes, np.int64).reshape(-1, 2), model.version)


def describe(recording: Recording) -> str:
    """One line for logs."""
    return json.dumps({"images": recording.n_images, "grid": recording.n, "model": recording.model_version})
