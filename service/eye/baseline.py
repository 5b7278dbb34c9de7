"""The full-image baseline (Section V-F): the same detector over the whole image.

Raw boxes are counted per grid cell and the cell with the highest count is the face -- the
paper's way of turning a profusion of Viola-Jones boxes into one location. With a detector
that scores its boxes (the CNN), cells are ranked by the sum of their boxes' scores, so
the most confident face wins rather than an arbitrary one (for the cascade, whose boxes
all score 1, this is the count).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from .detectors import Detector, check_gray
from .grid import Grid
from .model import EyeModel
from .results import Face, SearchResult
from .faces import estimate_box, face_mask
from .foveal_view import detect_scored

def full_scan(gray: np.ndarray, model: EyeModel, detector: Detector, max_faces: int = 1, min_votes: int | None = None,
              scale: float = 1.0) -> SearchResult:
    """Scan the whole image and take the argmax cell of the box counts.

    Parameters
    ----------
    gray : (H, W) uint8
    model : EyeModel
        Only its grid size is used.
    detector : Detector
    max_faces : int
        Report up to this many faces, each the argmax after suppressing earlier faces' cells.
    min_votes : int, optional
        A cell with fewer boxes is not a face; default: the detector's
        :attr:`~service.eye.detectors.Detector.min_votes` (3 for the cascade's raw boxes,
        1 for a CNN's one box per face).
    scale : float
        Scan the image resized by this factor (area interpolation; ``(0, 1]``), its boxes
        mapped back to ``gray``'s pixels: a face of side ``s`` is seen at ``s * scale``, and
        the detector's cost falls with the pixels (the CNN at 720p: 181 ms; 79 ms at 0.75;
        44 ms at 0.5). 1: the paper's baseline, every pixel.

    Returns
    -------
    SearchResult
        ``method="full"``; ``map_probability`` is the share of all box scores in ``map_cell``;
        ``no_face_probability`` is 1.0 when no cell has ``min_votes`` boxes, else 0.0 (the
        baseline has no belief, only a decision).
    """
    t0 = time.perf_counter()
    if min_votes is None:
        min_votes = detector.min_votes
    gray = check_gray(gray, min_side=model.grid_size)
    h, w = gray.shape
    grid = Grid(w, h, model.grid_size)
    if not 0.0 < scale <= 1.0:
        raise ValueError(f"scale must be in (0, 1], got {scale}")
    sw, sh = max(1, round(w * scale)), max(1, round(h * scale))
    small = gray if (sw, sh) == (w, h) else cv2.resize(gray, (sw, sh), interpolation=cv2.INTER_AREA)
    boxes, scores = detect_scored(detector, small)
    boxes = boxes.astype(float) * np.array([w / sw, h / sh, w / sw, h / sh])
    counts = grid.count_boxes(boxes)
    weight = grid.sum_per_cell(boxes, scores)
    total = max(float(weight.sum()), 1e-12)
    row, col = divmod(int(np.argmax(weight)), grid.n)
    map_cell = (col, row)
    faces: list[Face] = []
    best = grid.max_per_cell(boxes, scores)
    work = np.where(counts >= min_votes, weight, -1.0)
    for _ in range(max_faces):
        r, c = divmod(int(np.argmax(work)), grid.n)
        if work[r, c] < 0:
            break
        box = estimate_box(boxes, grid, (c, r))
        faces.append(Face(box, grid.cell_center(c, r), (c, r), float(weight[r, c]) / total, round=len(faces) + 1,
                          score=float(best[r, c])))
        work[face_mask(grid, box, (c, r))] = -1.0
    return SearchResult(
        method="full",
        image_size=(w, h),
        faces=tuple(faces),
        map_cell=map_cell,
        map_probability=float(weight[row, col]) / total,
        no_face_probability=0.0 if faces else 1.0,
        entropy=0.0,
        n_fixations=0,
        search_ms=(time.perf_counter() - t0) * 1000.0,
        detector_pixels=sw * sh,
    )
