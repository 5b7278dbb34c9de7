"""Scene backgrounds: mosaics of scikit-image sample pictures that show no people.

A background is 1..``max_tiles`` different pictures in rectangles cut at random
(:func:`split_frame`), each scaled by a random factor, mirror-tiled, cropped and flipped to
its rectangle (:func:`fill`). Everything is drawn from the generator passed in.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

#: scikit-image sample pictures used as backgrounds: they load offline and show no people
#: (``astronaut`` and ``camera`` are left out on purpose).
BACKGROUNDS: tuple[str, ...] = (
    "brick", "grass", "gravel", "coffee", "chelsea", "clock", "coins", "horse",
    "hubble_deep_field", "immunohistochemistry", "moon", "retina", "rocket", "text", "cell", "page",
)
MAX_TILES = 4
"""Most pictures in one background mosaic."""
CUT_RANGE = (0.3, 0.7)
"""A guillotine cut falls at a uniform fraction in this range of the piece's long side."""
SCALE_RANGE = (0.5, 2.0)
"""A picture is scaled log-uniformly to this range of times the region's long side."""
FLIP_PROBABILITY = 0.5
"""Chance of each flip (left-right, up-down) of a filled region."""


@lru_cache(maxsize=len(BACKGROUNDS))  # one read-only picture per name, decoded once per process
def background_picture(name: str) -> np.ndarray:
    """(H, W, 3) uint8 BGR: one scikit-image sample picture (grey ones copied to 3 channels)."""
    if name not in BACKGROUNDS:
        raise ValueError(f"unknown background {name!r}; choose from {', '.join(BACKGROUNDS)}")
    try:
        from skimage import data
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ValueError("scenes need scikit-image for the backgrounds: pip install scikit-image") from exc
    img = np.asarray(getattr(data, name)())
    if img.dtype == bool:
        img = img.astype(np.uint8) * 255
    img = img.astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGR)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    img.setflags(write=False)
    return img


def split_frame(rng: np.random.Generator, w: int, h: int, k: int) -> list[tuple[int, int, int, int]]:
    """``k`` rectangles ``(x, y, w, h)`` tiling a ``w x h`` frame by random guillotine cuts.

    The largest piece is cut across its long side at a uniform fraction in :data:`CUT_RANGE`.
    """
    rects = [(0, 0, w, h)]
    while len(rects) < k:
        i = int(np.argmax([r[2] * r[3] for r in rects]))  # cut the largest piece
        x, y, rw, rh = rects.pop(i)
        if rw >= rh:
            c = int(round(rw * rng.uniform(*CUT_RANGE)))
            rects[i:i] = [(x, y, c, rh), (x + c, y, rw - c, rh)]
        else:
            c = int(round(rh * rng.uniform(*CUT_RANGE)))
            rects[i:i] = [(x, y, rw, c), (x, y + c, rw, rh - c)]
    return rects


def fill(rng: np.random.Generator, picture: np.ndarray, w: int, h: int) -> np.ndarray:
    """(h, w, 3) uint8: ``picture`` scaled by a random factor, mirror-tiled, cropped, flipped.

    The scale is log-uniform in [0.5, 2] times the size of the region's long side over the
    picture's long side, so a picture fills about 0.5-2 times the region before tiling.
    """
    ph, pw = picture.shape[:2]
    lo, hi = SCALE_RANGE
    s = max(w, h) / max(pw, ph) * math.exp(rng.uniform(math.log(lo), math.log(hi)))
    sw, sh = max(1, int(round(pw * s))), max(1, int(round(ph * s)))
    img = cv2.resize(picture, (sw, sh), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    if sw < w or sh < h:  # mirror-tile (no seams) up to the region's size
        img = np.pad(img, ((0, max(0, h - sh)), (0, max(0, w - sw)), (0, 0)), mode="symmetric")
    y0 = int(rng.integers(0, img.shape[0] - h + 1))
    x0 = int(rng.integers(0, img.shape[1] - w + 1))
    img = img[y0:y0 + h, x0:x0 + w]
    if rng.random() < FLIP_PROBABILITY:
        img = img[:, ::-1]
    if rng.random() < FLIP_PROBABILITY:
        img = img[::-1]
    return img


def make_background(rng: np.random.Generator, size: tuple[int, int],
                    max_tiles: int = MAX_TILES) -> tuple[np.ndarray, tuple[str, ...]]:
    """A background for one scene.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : (int, int)
        ``(width, height)``.
    max_tiles : int
        A mosaic of 1..``max_tiles`` different pictures, cut at random.

    Returns
    -------
    (H, W, 3) uint8 BGR image, and the names of the pictures used (one per tile).
    """
    w, h = size
    k = int(rng.integers(1, max_tiles + 1))
    names = tuple(str(BACKGROUNDS[i]) for i in rng.choice(len(BACKGROUNDS), size=k, replace=False))
    out = np.empty((h, w, 3), np.uint8)
    for (x, y, rw, rh), name in zip(split_frame(rng, w, h, k), names):
        out[y:y + rh, x:x + rw] = fill(rng, background_picture(name), rw, rh)
    return out, names
