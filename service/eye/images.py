"""Images as the eye reads them: grayscale, possibly decoded at a reduced resolution.

The eye never needs more pixels than its finest glimpse renders (see
:attr:`~service.eye.fovea.FoveaPlan.reduction`). JPEG can be decoded directly at 1/2, 1/4
or 1/8 of its size by libjpeg's DCT scaling (OpenCV's ``IMREAD_REDUCED_GRAYSCALE_*``),
which skips most of the inverse DCT and all of the full-size colour conversion. A
:class:`ReducedImage` keeps the reduced pixels with the full-resolution size they stand
for, so the grid, the patches and every box stay in full-resolution pixels.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import cv2
import numpy as np
from PIL import Image

from .grid import Rect

_REDUCED_FLAGS = {
    1: cv2.IMREAD_GRAYSCALE,
    2: cv2.IMREAD_REDUCED_GRAYSCALE_2,
    4: cv2.IMREAD_REDUCED_GRAYSCALE_4,
    8: cv2.IMREAD_REDUCED_GRAYSCALE_8,
}
_EXIF_ORIENTATION = 0x0112


class DecodeError(ValueError):
    """The bytes are not an image OpenCV and Pillow can read."""


@dataclass(frozen=True)
class ReducedImage:
    """A grayscale image decoded at ``1 / reduction`` of its size.

    Attributes
    ----------
    pixels : (ceil(H / reduction), ceil(W / reduction)) uint8
    reduction : int
        1, 2, 4 or 8.
    width, height : int
        The full-resolution size the pixels stand for.
    """

    pixels: np.ndarray
    reduction: int
    width: int
    height: int

    @classmethod
    def full(cls, gray: np.ndarray) -> "ReducedImage":
        """A full-resolution image, ``(H, W) uint8``."""
        h, w = gray.shape[:2]
        return cls(gray, 1, w, h)

    def crop(self, rect: Rect) -> np.ndarray:
        """The pixels covering a full-resolution rectangle, at this image's reduction.

        Returns
        -------
        (h', w') uint8
            About ``(rect.h / reduction, rect.w / reduction)``, at least 1 x 1.
        """
        k = self.reduction
        if k == 1:
            return self.pixels[rect.y : rect.y + rect.h, rect.x : rect.x + rect.w]
        h, w = self.pixels.shape
        x0, y0 = min(rect.x // k, w - 1), min(rect.y // k, h - 1)
        x1 = min(w, max(x0 + 1, -(-(rect.x + rect.w) // k)))
        y1 = min(h, max(y0 + 1, -(-(rect.y + rect.h) // k)))
        return self.pixels[y0:y1, x0:x1]


def image_size(data: bytes) -> tuple[int, int]:
    """``(width, height)`` of encoded image bytes after EXIF orientation, from the header
    only (nothing is decoded).

    Raises
    ------
    DecodeError
    """
    try:
        with Image.open(io.BytesIO(data)) as im:
            w, h = im.size
            orientation = im.getexif().get(_EXIF_ORIENTATION, 1)
    except Exception as e:  # Pillow raises several types for bad bytes
        raise DecodeError(f"cannot read the image header: {e}") from None
    return (h, w) if orientation in (5, 6, 7, 8) else (w, h)


def decode_gray(data: bytes, reduction: int = 1, size: tuple[int, int] | None = None) -> ReducedImage:
    """Decode image bytes to grayscale at ``1 / reduction`` (DCT scaling for JPEG; other
    formats are decoded in full and reduced by OpenCV).

    Parameters
    ----------
    data : bytes
    reduction : {1, 2, 4, 8}
    size : (width, height), optional
        The full-resolution size if already known (:func:`image_size`).

    Returns
    -------
    ReducedImage

    Raises
    ------
    DecodeError
    """
    if reduction not in _REDUCED_FLAGS:
        raise ValueError(f"reduction must be one of {sorted(_REDUCED_FLAGS)}, got {reduction}")
    pixels = cv2.imdecode(np.frombuffer(data, np.uint8), _REDUCED_FLAGS[reduction])
    if pixels is None:
        raise DecodeError("OpenCV cannot decode the image")
    if reduction == 1:
        h, w = pixels.shape
        return ReducedImage(pixels, 1, w, h)
    w, h = size if size is not None else image_size(data)
    return ReducedImage(pixels, reduction, w, h)
