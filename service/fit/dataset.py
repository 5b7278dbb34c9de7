"""Datasets in the project's format: ``images/`` + ``labels.csv`` (file,cx,cy,size,width,height).

See ``../shared/datasets/README.md``. One labelled face per row.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..engine.decode import DecodeError, ImageLimits, decode_image
from ..eye.grid import Grid, Rect


@dataclass(frozen=True)
class LabelledImage:
    """One row of ``labels.csv``: the face centre ``(cx, cy)`` and square side ``size``."""

    path: Path
    cx: float
    cy: float
    size: float
    width: int
    height: int

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def box(self) -> Rect:
        """The labelled square face box."""
        s = self.size
        return Rect(int(round(self.cx - s / 2)), int(round(self.cy - s / 2)), int(round(s)), int(round(s)))

    def cell(self, n: int) -> tuple[int, int]:
        """``(col, row)`` of the face on an ``n x n`` grid."""
        return Grid(self.width, self.height, n).cell_of(self.cx, self.cy)


class DatasetError(ValueError):
    """The folder is not in the dataset format."""


def load_dataset(root: str | Path, limit: int | None = None) -> list[LabelledImage]:
    """Read ``root/labels.csv``.

    Parameters
    ----------
    root : path
        A folder with ``images/`` and ``labels.csv``.
    limit : int, optional
        Keep the first ``limit`` rows.
    """
    root = Path(root)
    labels = root / "labels.csv"
    if not labels.is_file():
        raise DatasetError(f"{root} is not a dataset folder: {labels} is missing")
    items: list[LabelledImage] = []
    with labels.open(newline="") as fh:
        reader = csv.DictReader(fh)
        need = {"file", "cx", "cy", "size", "width", "height"}
        if not need <= set(reader.fieldnames or []):
            raise DatasetError(f"{labels} needs columns {sorted(need)}, has {reader.fieldnames}")
        for row in reader:
            items.append(
                LabelledImage(
                    path=root / "images" / row["file"],
                    cx=float(row["cx"]),
                    cy=float(row["cy"]),
                    size=float(row["size"]),
                    width=int(row["width"]),
                    height=int(row["height"]),
                )
            )
            if limit is not None and len(items) >= limit:
                break
    if not items:
        raise DatasetError(f"{labels} has no rows")
    return items


def read_gray(path: str | Path) -> np.ndarray:
    """Decode an image file to (H, W) uint8 grayscale with the service's decoder
    (:func:`~service.engine.decode.decode_image`: EXIF orientation applied, full
    resolution), so a model is fitted and evaluated on the pixels the service searches.

    Raises
    ------
    DatasetError
        If the file cannot be read or is not an image.
    """
    try:
        return decode_image(Path(path).read_bytes(), ImageLimits()).gray
    except (OSError, DecodeError) as e:
        raise DatasetError(f"cannot read image {path}: {e}") from None


def fold_assignment(n_items: int, n_folds: int, seed: int = 0) -> np.ndarray:
    """(n_items,) int: a seeded random assignment to ``n_folds`` equal groups (Section V-E:
    "randomly assigned to 7 groups of 500")."""
    rng = np.random.default_rng(seed)
    folds = np.arange(n_items) % n_folds
    return rng.permutation(folds)
