"""The paper's detector: OpenCV's Viola-Jones cascade, raw (ungrouped) detections."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np

from .detectors import DetectorSpec, check_gray, no_boxes

DEFAULT_CASCADE = "haarcascade_frontalface_alt2.xml"
"""The paper's cascade (OpenCV's frontal face alt2, 20 x 20 window)."""
PAPER_SCALE_FACTOR = 1.1
"""OpenCV's default pyramid step, the paper's setting (Section V-F)."""
MIN_VOTES = 3
"""Boxes a cell needs for the full scan to call it a face (OpenCV's default minNeighbors)."""


def resolve_cascade(cascade: str) -> Path:
    """The cascade file: a path as given, or a name in OpenCV's bundled data."""
    p = Path(cascade)
    if not p.is_file():
        p = Path(cv2.data.haarcascades) / cascade
    if not p.is_file():
        raise FileNotFoundError(f"cascade {cascade!r} not found (nor in {cv2.data.haarcascades})")
    return p


@dataclass(frozen=True)
class HaarSpec(DetectorSpec):
    """OpenCV's cascade with its ``detectMultiScale`` parameters.

    Parameters
    ----------
    cascade : str
        Cascade file, a name in ``cv2.data.haarcascades`` or a path.
    scale_factor : float
        Pyramid step of ``detectMultiScale``.
    min_neighbors : int
        0 = raw, ungrouped detections (the original toolbox).
    min_size, max_size : int
        Box side limits in pixels of the searched image; 0 means none.
    """

    name: ClassVar[str] = "haar"
    takes_scale_factor: ClassVar[bool] = True
    default_model: ClassVar[str | None] = "genki-haar"
    model_dir_setting: ClassVar[str | None] = "model_dir"

    cascade: str = DEFAULT_CASCADE
    scale_factor: float = PAPER_SCALE_FACTOR
    min_neighbors: int = 0

    def build(self) -> "HaarCascade":
        return HaarCascade(self)

    def describe(self) -> dict[str, Any]:
        """The parameters, with the cascade file's SHA-256 for provenance."""
        sha = hashlib.sha256(resolve_cascade(self.cascade).read_bytes()).hexdigest()
        return {**super().describe(), "cascade_sha256": sha}

    @classmethod
    def _recorded_only(cls) -> tuple[str, ...]:
        return ("cascade_sha256",)


class HaarCascade:
    """OpenCV Viola-Jones cascade, raw detections (``minNeighbors=0``) by default.

    Examples
    --------
    >>> det = HaarSpec().build()
    >>> det.detect_scored(np.zeros((40, 40), np.uint8))[0].shape
    (0, 4)
    """

    min_votes = MIN_VOTES

    def __init__(self, spec: HaarSpec) -> None:
        path = resolve_cascade(spec.cascade)
        self._cascade = cv2.CascadeClassifier(str(path))
        if self._cascade.empty():
            raise ValueError(f"OpenCV could not load cascade {path}")
        self.spec = spec
        w, h = self._cascade.getOriginalWindowSize()
        self.window = (int(w), int(h))

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Raw boxes ``(m, 4) int32`` on ``gray`` ``(H, W) uint8`` and their scores ``(m,)``
        (all 1: raw cascade hits are votes)."""
        gray = check_gray(gray)
        lo = max(min_size, self.spec.min_size)
        hi = max_size if max_size else self.spec.max_size
        if self.spec.max_size:
            hi = min(hi, self.spec.max_size)
        h, w = gray.shape
        if h < self.window[1] or w < self.window[0] or (hi and hi < max(self.window)):
            return no_boxes()
        boxes = self._cascade.detectMultiScale(
            gray,
            scaleFactor=self.spec.scale_factor,
            minNeighbors=self.spec.min_neighbors,
            minSize=(lo, lo),
            maxSize=(hi, hi) if hi else (0, 0),
        )
        boxes = np.asarray(boxes, np.int32).reshape(-1, 4)
        return boxes, np.ones(len(boxes))
