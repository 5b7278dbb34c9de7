"""The L x L grid that tiles an image: the state, action and observation space.

Butko & Movellan (Section V-B, V-E) cover every image with a 21 x 21 grid; the face is
"in" the cell whose pixel span contains its centre, a fixation is a cell, and an
observation is one count per cell. Cell edges are at ``floor(W * i / L)`` (columns) and
``floor(H * i / L)`` (rows), the convention of the dataset README.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

GRID_SIZE = 21
"""The paper's grid: 21 x 21 = 441 cells (Section V-E)."""


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in pixels: top-left ``(x, y)``, size ``(w, h)``."""

    x: int
    y: int
    w: int
    h: int

    @property
    def area(self) -> int:
        return self.w * self.h

    @property
    def center(self) -> tuple[float, float]:
        """The centre ``(x, y)``, pixels."""
        return self.x + self.w / 2.0, self.y + self.h / 2.0


@dataclass(frozen=True)
class Grid:
    """Pixel <-> cell geometry of an ``n x n`` grid over a ``width x height`` image.

    Parameters
    ----------
    width, height : int
        Image size in pixels; both must be >= ``n`` so that every cell holds a pixel.
    n : int
        Cells per side (21 in the paper).

    Examples
    --------
    >>> g = Grid(210, 105)
    >>> g.cell_of(15.0, 4.9)
    (1, 0)
    >>> g.cell_rect(1, 0)
    Rect(x=10, y=0, w=10, h=5)
    """

    width: int
    height: int
    n: int = GRID_SIZE

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ValueError(f"grid size must be >= 1, got {self.n}")
        if self.width < self.n or self.height < self.n:
            raise ValueError(
                f"image {self.width}x{self.height} is smaller than the {self.n}x{self.n} grid"
            )

    @cached_property
    def x_edges(self) -> np.ndarray:
        """(n + 1,) int64: column edges ``floor(W * i / n)``; cell c spans [e[c], e[c+1])."""
        return (self.width * np.arange(self.n + 1)) // self.n

    @cached_property
    def y_edges(self) -> np.ndarray:
        """(n + 1,) int64: row edges ``floor(H * i / n)``."""
        return (self.height * np.arange(self.n + 1)) // self.n

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The ``(col, row)`` of the cell containing pixel ``(x, y)``, clipped to the grid."""
        cols, rows = self.cells_of(np.array([x], float), np.array([y], float))
        return int(cols[0]), int(rows[0])

    def cells_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`cell_of`.

        Parameters
        ----------
        x, y : (m,) float
            Pixel coordinates (x = column, y = row).

        Returns
        -------
        cols, rows : (m,) int64
            Cell indices, clipped into ``[0, n - 1]``.
        """
        cols = np.searchsorted(self.x_edges, np.asarray(x, float), side="right") - 1
        rows = np.searchsorted(self.y_edges, np.asarray(y, float), side="right") - 1
        return np.clip(cols, 0, self.n - 1), np.clip(rows, 0, self.n - 1)

    def cell_rect(self, col: int, row: int) -> Rect:
        """The pixel rectangle of one cell."""
        return self.span_rect(col, col + 1, row, row + 1)

    def span_rect(self, col0: int, col1: int, row0: int, row1: int) -> Rect:
        """The pixel rectangle covering cells ``[col0, col1) x [row0, row1)``."""
        x0, x1 = int(self.x_edges[col0]), int(self.x_edges[col1])
        y0, y1 = int(self.y_edges[row0]), int(self.y_edges[row1])
        return Rect(x0, y0, x1 - x0, y1 - y0)

    def cell_center(self, col: int, row: int) -> tuple[float, float]:
        """Pixel centre ``(x, y)`` of a cell."""
        r = self.cell_rect(col, row)
        return r.center

    def count_boxes(self, boxes: np.ndarray, cap: int | None = None) -> np.ndarray:
        """Count boxes per cell by their centres (Fig. 11).

        Parameters
        ----------
        boxes : (m, 4) array
            ``(x, y, w, h)`` in image pixels.
        cap : int, optional
            Clip counts at this value (``C_max`` = 9 in the paper).

        Returns
        -------
        counts : (n, n) int32
            ``counts[row, col]``.
        """
        counts = np.zeros((self.n, self.n), np.int32)
        if len(boxes):
            cols, rows = self.box_cells(boxes)
            np.add.at(counts, (rows, cols), 1)
        if cap is not None:
            np.minimum(counts, cap, out=counts)
        return counts

    def box_cells(self, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(cols, rows)``, each ``(m,)`` int64: the cell of each ``(x, y, w, h)`` box's centre."""
        b = np.asarray(boxes, float).reshape(-1, 4)
        return self.cells_of(b[:, 0] + b[:, 2] / 2.0, b[:, 1] + b[:, 3] / 2.0)

    def sum_per_cell(self, boxes: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """(n, n) float64: the sum of the scores of the boxes centred in each cell."""
        out = np.zeros((self.n, self.n))
        if len(boxes):
            cols, rows = self.box_cells(boxes)
            np.add.at(out, (rows, cols), np.asarray(scores, float))
        return out

    def max_per_cell(self, boxes: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """Largest box score per cell (cells without a box: 0).

        Parameters
        ----------
        boxes : (m, 4) array
            ``(x, y, w, h)`` in image pixels.
        scores : (m,) array

        Returns
        -------
        (n, n) float64
            ``out[row, col]``.
        """
        out = np.zeros((self.n, self.n))
        if len(boxes):
            cols, rows = self.box_cells(boxes)
            np.maximum.at(out, (rows, cols), np.asarray(scores, float))
        return out


def cell_distance(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Euclidean distance between two ``(col, row)`` cells, in grid cells (the paper's error)."""
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))
