"""Pillow's pixel modes to the gray image the eye searches (and RGB for drawing).

Colour goes to gray with OpenCV's ITU-R BT.601 weights (0.299, 0.587, 0.114); a JPEG decoded
straight to luma by libjpeg (see :mod:`service.engine.decode`) gives the same values.
Transparency is composited over white; 16-bit samples are scaled by 1/257; 32-bit integer
and float images are scaled from their value range.
"""

from __future__ import annotations

import cv2
import numpy as np
from PIL import Image

BACKGROUND = 255
"""Gray level transparent pixels are composited over (white, as most viewers show them)."""


def to_gray(im: Image.Image, keep_color: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """(H, W) uint8 gray and optionally (H, W, 3) uint8 RGB from any Pillow mode."""
    mode = im.mode
    has_alpha = mode in ("RGBA", "LA", "PA", "La", "RGBa") or (
        mode in ("P", "L", "RGB") and "transparency" in im.info
    )
    if has_alpha:
        rgba = np.asarray(im.convert("RGBA"), dtype=np.float32)
        alpha = rgba[..., 3:4] / 255.0
        rgb = np.rint(rgba[..., :3] * alpha + BACKGROUND * (1.0 - alpha)).astype(np.uint8)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        return np.ascontiguousarray(gray), (rgb if keep_color else None)
    if mode in ("L", "1") or mode.startswith("I") or mode == "F":
        gray = np.asarray(im.convert("L")) if mode == "1" else to_uint8(im)
        gray = np.ascontiguousarray(gray)
        rgb = np.repeat(gray[..., None], 3, axis=2) if keep_color else None
        return gray, rgb
    rgb = np.asarray(im.convert("RGB"))
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(gray), (np.ascontiguousarray(rgb) if keep_color else None)


def to_uint8(im: Image.Image) -> np.ndarray:
    """Single-channel modes to uint8.

    ``L`` as is; ``I;16*`` (16-bit) divided by 257, so 65535 -> 255; ``I`` (32-bit int, e.g.
    16-bit PNGs on some Pillow versions) as is when it fits in 0..255, divided by 257 when
    it fits in 0..65535, else stretched from its min..max; ``F`` times 255 when in 0..1,
    else stretched from its min..max.
    """
    mode = im.mode
    if mode == "L":
        return np.asarray(im)
    a = np.asarray(im)
    if mode.startswith("I;16"):
        a = a.astype(np.uint32)
        return ((a * 255 + 32767) // 65535).astype(np.uint8)
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        a = np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)
    lo, hi = (float(a.min()), float(a.max())) if a.size else (0.0, 0.0)
    if mode == "F" and lo >= 0.0 and hi <= 1.0:
        scaled = a * 255.0
    elif mode != "F" and lo >= 0 and hi <= 255:
        scaled = a
    elif mode != "F" and lo >= 0 and hi <= 65535:
        scaled = a / 257.0
    elif hi > lo:
        scaled = (a - lo) * (255.0 / (hi - lo))
    else:
        scaled = np.zeros_like(a)
    return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)
