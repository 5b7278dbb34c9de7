"""Pasting one labelled face into a scene: cut, scale, place and blend.

Coordinates follow the label convention of :class:`~service.fit.dataset.LabelledImage`:
pixel ``i`` covers ``[i, i + 1)``. ``cv2.resize`` maps pixel edges to pixel edges, so scaling
by ``f`` maps ``x`` to ``x * f`` exactly, and the returned labels are where the face really is.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from ..fit.dataset import DatasetError, LabelledImage

CONTEXT = 2.0
"""Default side of the square cut around a face, in face sides."""
ELLIPSE_AXES = (0.95, 1.0)
"""Semi-axes (x, y) of the blending ellipse, in face sides."""
FEATHER = 0.45
"""The blend fades from opaque to 0 over this outer share of the ellipse's radius."""
EDGE_RAMP = 0.2
"""The blend also fades to 0 within this many face sides of the cut's edges."""


def face_crop(image: np.ndarray, face: LabelledImage, context: float = CONTEXT) -> tuple[np.ndarray, float, float]:
    """The square of side ``context * face.size`` around the face, clipped to the image.

    Parameters
    ----------
    image : (H, W, 3) uint8
        The face source image (``face.path`` decoded).

    Returns
    -------
    crop : (h, w, 3) uint8
    u, v : float
        The face centre in crop coordinates.
    """
    half = context * face.size / 2
    x0, y0 = max(0, math.floor(face.cx - half)), max(0, math.floor(face.cy - half))
    x1 = min(image.shape[1], math.ceil(face.cx + half))
    y1 = min(image.shape[0], math.ceil(face.cy + half))
    if x1 <= x0 or y1 <= y0:
        raise DatasetError(f"{face.path}: the label ({face.cx}, {face.cy}) is outside the image")
    return image[y0:y1, x0:x1], face.cx - x0, face.cy - y0


def soft_mask(h: int, w: int, u: float, v: float, side: float) -> np.ndarray:
    """(h, w) float32 alpha in [0, 1]: a feathered ellipse around the face at ``(u, v)``.

    Opaque inside about 0.55 of the ellipse (semi-axes 0.95 and 1.0 face sides), fading to 0
    at its rim with a smoothstep, and also fading to 0 within 0.2 face sides of the crop's
    edges, so no straight edge of the crop shows.
    """
    ax, ay = ELLIPSE_AXES
    x = (np.arange(w, dtype=np.float32) + 0.5 - u) / (ax * side)
    y = (np.arange(h, dtype=np.float32) + 0.5 - v) / (ay * side)
    r = np.sqrt(x[None, :] ** 2 + y[:, None] ** 2)
    t = np.clip((1.0 - r) / FEATHER, 0.0, 1.0)
    alpha = t * t * (3 - 2 * t)
    ramp = max(1.0, EDGE_RAMP * side)
    ex = np.minimum(np.arange(w) + 0.5, w - np.arange(w) - 0.5) / ramp
    ey = np.minimum(np.arange(h) + 0.5, h - np.arange(h) - 0.5) / ramp
    edge = np.clip(np.minimum(ex[None, :], ey[:, None]), 0.0, 1.0).astype(np.float32)
    return alpha * edge


def paste_face(rng: np.random.Generator, scene: np.ndarray, image: np.ndarray, face: LabelledImage,
               side: float, context: float = CONTEXT) -> tuple[float, float, float]:
    """Paste the face of ``image`` into ``scene`` (in place) at a random place, face side ``side``.

    Parameters
    ----------
    rng : numpy.random.Generator
    scene : (H, W, 3) uint8
        Modified in place.
    image : (h, w, 3) uint8
        The face source, labelled by ``face``.
    side : float
        Target face side in scene pixels (at most the frame's short side).

    Returns
    -------
    cx, cy, size : float
        Where the face is in ``scene``: the face box lies fully inside the frame.
    """
    H, W = scene.shape[:2]
    crop, u, v = face_crop(image, face, context)
    ch, cw = crop.shape[:2]
    f = side / face.size
    nw, nh = max(1, int(round(cw * f))), max(1, int(round(ch * f)))
    fx, fy = nw / cw, nh / ch  # the scale actually applied (edge-aligned, see module doc)
    big = cv2.resize(crop, (nw, nh), interpolation=cv2.INTER_AREA if f < 1 else cv2.INTER_CUBIC)
    u, v, s = u * fx, v * fy, face.size * (fx + fy) / 2
    # integer offset (px, py) with the face box [px + u - s/2, px + u + s/2] inside [0, W]
    lo_x, hi_x = math.ceil(s / 2 - u), math.floor(W - s / 2 - u)
    lo_y, hi_y = math.ceil(s / 2 - v), math.floor(H - s / 2 - v)
    if hi_x < lo_x or hi_y < lo_y:
        raise ValueError(f"a face of side {s:.1f} px does not fit in a {W}x{H} frame")
    px, py = int(rng.integers(lo_x, hi_x + 1)), int(rng.integers(lo_y, hi_y + 1))
    alpha = soft_mask(nh, nw, u, v, s)
    # the part of the pasted patch that falls inside the frame
    sx0, sy0 = max(0, -px), max(0, -py)
    sx1, sy1 = min(nw, W - px), min(nh, H - py)
    a = alpha[sy0:sy1, sx0:sx1, None]
    region = scene[py + sy0:py + sy1, px + sx0:px + sx1]
    blend = a * big[sy0:sy1, sx0:sx1].astype(np.float32) + (1 - a) * region.astype(np.float32)
    region[...] = np.clip(np.rint(blend), 0, 255).astype(np.uint8)
    return px + u, py + v, s


def read_color(path: str | Path) -> np.ndarray:
    """Decode an image file to (H, W, 3) uint8 BGR (EXIF orientation applied, like ``read_gray``)."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"cannot read image {path}")
    return img
