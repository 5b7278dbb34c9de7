"""Test detectors: real backends of the engine (they implement the
:class:`~service.eye.detectors.Detector` protocol), made up for the tests, and the spec that
hands one to a model or a :class:`~service.engine.backend.Backend`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from service.eye.detectors import DetectorSpec


class BoxDetector:
    """Base of test detectors that give boxes only: every box scores 1, as a cascade's.

    Subclasses implement ``boxes(gray, min_size, max_size) -> (m, 4)``.
    """

    window = (20, 20)
    min_votes = 3

    def boxes(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> np.ndarray:
        raise NotImplementedError

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        b = np.asarray(self.boxes(gray, min_size, max_size), np.int32).reshape(-1, 4)
        return b, np.ones(len(b))


class Squares(BoxDetector):
    """Three raw boxes on each bright (> 200) square, as a cascade gives several boxes per
    face: any number of "faces" in one image (needs scipy)."""

    def boxes(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> np.ndarray:
        from scipy import ndimage

        lab, _ = ndimage.label(gray > 200)
        out = []
        for y, x in ndimage.find_objects(lab):
            out += [[x.start, y.start, x.stop - x.start, y.stop - y.start]] * 3
        return np.array(out, np.int32).reshape(-1, 4)


@dataclass(frozen=True)
class GivenDetector(DetectorSpec):
    """A spec that builds nothing: it hands out the one test detector it was given (the
    test detectors are thread-safe enough for the tests)."""

    name: ClassVar[str] = "given"
    takes_scale_factor: ClassVar[bool] = True
    detector: Any = field(default=None, compare=False)
    scale_factor: float = 1.1

    def build(self) -> Any:
        return self.detector

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "detector": type(self.detector).__name__}
