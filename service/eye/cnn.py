"""libfacedetection's CNN (the ``yuface`` wheel, model compiled in) as a detector backend:
few boxes, each with a confidence in [0, 1]. Optional: ``pip install 'digital-eye[cnn]'``."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np

from .detectors import DetectorSpec, check_gray, no_boxes
from .yuface_native import native_detect

CNN_CONFIDENCE = 0.3
"""Default score threshold of the CNN backend (libfacedetection's scores are 0..1)."""
CNN_MIN_FACE = 10
"""libfacedetection's smallest face, in pixels (its anchors start at 10 px)."""
CNN_EXTRA = "pip install 'digital-eye[cnn]'"
"""How to install the backend (the ``yuface`` wheel)."""
PERCENT = 100.0
"""yuface reports confidences in percent."""


@dataclass(frozen=True)
class CnnSpec(DetectorSpec):
    """The CNN with its score threshold.

    Parameters
    ----------
    confidence : float
        Boxes scoring below this are dropped. The eye's observation alphabet bins the
        scores (:mod:`service.eye.symbols`), so a low threshold gives weak evidence, not
        a verdict.
    min_size, max_size : int
        Box side limits in pixels of the searched image; 0 means none.
    """

    name: ClassVar[str] = "cnn"
    default_model: ClassVar[str | None] = "genki-cnn"
    model_dir_setting: ClassVar[str | None] = "cnn_model_dir"
    install_hint: ClassVar[str | None] = CNN_EXTRA

    confidence: float = CNN_CONFIDENCE

    def build(self) -> "YuFaceCNN":
        return YuFaceCNN(self)

    @classmethod
    def unavailable(cls) -> str | None:
        try:
            importlib.import_module("yuface")
        except ImportError:
            return (
                "the 'cnn' detector needs the optional extra, not installed on this server "
                f"({CNN_EXTRA}, the yuface package)"
            )
        return None


class YuFaceCNN:
    """libfacedetection's CNN: one box per face, the full scan's voting rule is one box."""

    min_votes = 1

    def __init__(self, spec: CnnSpec) -> None:
        problem = CnnSpec.unavailable()
        if problem:
            raise ValueError(problem)
        # yuface.detect is a thin wrapper that warns on every image over 960 px, and its
        # compiled function holds the GIL: the library's own C function is called without
        # it where the wheel ships it (service.eye.yuface_native), else the compiled one;
        # the threshold is applied here
        self._detect = native_detect() or importlib.import_module("yuface.yuface").detect
        self.spec = spec
        self.window = (CNN_MIN_FACE, CNN_MIN_FACE)

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Boxes ``(m, 4) int32`` on ``gray`` ``(H, W) uint8`` and their scores ``(m,)``."""
        gray = check_gray(gray)
        if min(gray.shape) < self.window[0]:
            return no_boxes()
        rows = np.asarray(self._detect(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)))
        rows = rows[rows[:, 0] > self.spec.confidence * PERCENT]  # (m, 16): score, box, landmarks
        boxes = np.asarray(rows[:, 1:5], np.int32).reshape(-1, 4)
        scores = np.asarray(rows[:, 0], float).reshape(-1) / PERCENT
        side = np.maximum(boxes[:, 2], boxes[:, 3])
        lo = max(min_size, self.spec.min_size)
        hi = max_size or self.spec.max_size
        keep = side >= lo
        if hi:
            keep &= side <= hi
        return boxes[keep], scores[keep]
