"""What the eye saw: the foveal reconstruction of a search (Fig. 10, bottom).

A drawing of the search, not part of it: kept apart from :mod:`service.eye.fovea` so the
fovea needs nothing of the model.
"""

from __future__ import annotations

import cv2
import numpy as np

from .fovea import plan_fovea
from .model import EyeModel
from .results import SearchResult


def reconstruct(gray: np.ndarray, model: EyeModel, result: SearchResult) -> np.ndarray:
    """What the eye actually saw (Fig. 10, bottom): every patch of the search shrunk to the
    common size and blown back up, finer patches drawn over coarser ones.

    Parameters
    ----------
    gray : (H, W) uint8
    model : EyeModel
    result : SearchResult
        Its trace gives the patches.

    Returns
    -------
    (H, W) uint8
    """
    h, w = gray.shape
    plan = plan_fovea(w, h, model.fovea, model.grid_size, window=None)
    by_scale = dict(zip(plan.scales, plan.sizes))
    canvas = np.full_like(gray, 127)
    # each distinct patch once, coarsest first, so finer ones are drawn over coarser ones
    patches = sorted({p.rect: p for f in result.fixations for p in f.patches}.values(), key=lambda p: -p.cells)
    for p in patches:
        r = p.rect
        if r.w < 1 or r.h < 1:
            continue
        cw, ch = p.size if min(p.size) > 0 else by_scale.get(p.cells, plan.common_size)
        crop = gray[r.y : r.y + r.h, r.x : r.x + r.w]
        small = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_AREA)
        canvas[r.y : r.y + r.h, r.x : r.x + r.w] = cv2.resize(small, (r.w, r.h), interpolation=cv2.INTER_LINEAR)
    return canvas
