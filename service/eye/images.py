"""Images as the eye reads them: grayscale, possibly decoded at a reduced resolution.

The eye never needs more pixels than its finest glimpse renders (see
:attr:`~service.eye.fovea.FoveaPlan.reduction`). JPEG can be decoded directly at 1/2, 1/4
or 1/8 of its size by libjpeg's DCT scaling (done by :mod:`service.engine.decode`), which
skips most of the inverse DCT and all of the full-size colour conversion. A
:class:`ReducedImage` keeps the reduced pixels with the full-resolution size they stand
for, so the grid, the patches and every box stay in full-resolution pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .detectors import check_gray, check_size
from .grid import Rect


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

    @classmethod
    def checked(cls, gray: "np.ndarray | ReducedImage", min_side: int = 1) -> "ReducedImage":
        """``gray`` as a :class:`ReducedImage` (a full-resolution ``(H, W) uint8`` array is
        wrapped), validated: grayscale uint8, both full-resolution sides ``>= min_side``.

        Raises
        ------
        ImageError
            From :func:`~service.eye.detectors.check_gray` / ``check_size``.
        """
        if isinstance(gray, ReducedImage):
            check_gray(gray.pixels)
            check_size(gray.width, gray.height, min_side)
            return gray
        return cls.full(check_gray(gray, min_side=min_side))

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
