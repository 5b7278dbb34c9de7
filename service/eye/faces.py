"""Turning raw detections into a face: its box, and the cells it occupies."""

from __future__ import annotations

import numpy as np

from .grid import Grid, Rect


def estimate_box(boxes: np.ndarray, grid: Grid, cell: tuple[int, int]) -> Rect:
    """A face box from the raw detections that voted for ``cell``.

    The median of the boxes whose centres fall in the cell; failing that, of those within
    1.5 cells; failing that, a square the size of the cell around its centre.

    Parameters
    ----------
    boxes : (m, 4) float
        Raw detections ``(x, y, w, h)`` in image pixels.
    grid : Grid
    cell : (col, row)
    """
    cx, cy = grid.cell_center(*cell)
    if len(boxes):
        b = np.asarray(boxes, float)
        cols, rows = grid.box_cells(b)
        d = np.hypot(cols - cell[0], rows - cell[1])
        for reach in (0.0, 1.5):
            sel = b[d <= reach]
            if len(sel):
                x, y, w, h = np.median(sel, axis=0)
                return Rect(int(round(x)), int(round(y)), int(round(w)), int(round(h)))
    r = grid.cell_rect(*cell)
    side = max(r.w, r.h)
    return Rect(int(round(cx - side / 2)), int(round(cy - side / 2)), side, side)


def face_mask(grid: Grid, box: Rect, cell: tuple[int, int]) -> np.ndarray:
    """(n, n) bool: the cells a found face occupies (its box, and at least its cell)."""
    c0, r0 = grid.cell_of(box.x, box.y)
    c1, r1 = grid.cell_of(box.x + box.w - 1, box.y + box.h - 1)
    mask = np.zeros((grid.n, grid.n), bool)
    mask[r0 : r1 + 1, c0 : c1 + 1] = True
    mask[cell[1], cell[0]] = True
    return mask
