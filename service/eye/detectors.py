"""Detector backends: a grayscale image in, raw candidate boxes out.

The digital eye treats the detector as a black box (Section V-B); its raw, ungrouped
boxes are the observations. A backend is a small class built from a frozen
:class:`DetectorSpec`; new backends register themselves with :func:`register_detector`
and the search code never changes. Detector objects are not thread-safe (OpenCV's
``CascadeClassifier`` is not): build one per thread, e.g. with :class:`PerThreadDetector`.
"""

from __future__ import annotations

import hashlib
import threading
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import cv2
import numpy as np

DEFAULT_CASCADE = "haarcascade_frontalface_alt2.xml"
"""The paper's cascade (OpenCV's frontal face alt2, 20 x 20 window)."""
PAPER_SCALE_FACTOR = 1.1
"""OpenCV's default pyramid step, the paper's setting (Section V-F)."""


class ImageError(ValueError):
    """The image cannot be searched (wrong type, shape, or too small)."""


def check_gray(image: np.ndarray, min_side: int = 1) -> np.ndarray:
    """Validate a grayscale image and return it C-contiguous.

    Parameters
    ----------
    image : (H, W) uint8
    min_side : int
        Smallest allowed height and width.

    Raises
    ------
    ImageError
        If ``image`` is not a 2-D uint8 array with both sides >= ``min_side``.
    """
    if not isinstance(image, np.ndarray):
        raise ImageError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ImageError(f"image must be uint8 grayscale, got dtype {image.dtype}")
    if image.ndim != 2:
        raise ImageError(f"image must be 2-D (H, W) grayscale, got shape {image.shape}")
    check_size(image.shape[1], image.shape[0], min_side)
    return np.ascontiguousarray(image)


def check_size(width: int, height: int, min_side: int = 1) -> None:
    """Raise :class:`ImageError` unless both sides are >= ``min_side`` px."""
    if height < min_side or width < min_side:
        raise ImageError(f"image {width}x{height} is too small: both sides must be >= {min_side} px")


class Detector(Protocol):
    """A face detector backend."""

    window: tuple[int, int]
    """Smallest face (w, h) in pixels the detector can report."""

    def detect(
        self, gray: np.ndarray, min_size: int = 0, max_size: int = 0
    ) -> np.ndarray:
        """Raw candidate boxes.

        Parameters
        ----------
        gray : (H, W) uint8
        min_size, max_size : int
            Box side limits in pixels of ``gray``; 0 means none.

        Returns
        -------
        boxes : (m, 4) int32
            ``(x, y, w, h)`` in pixels of ``gray``.
        """
        ...


@dataclass(frozen=True)
class DetectorSpec:
    """Which backend and with which parameters: the one source of truth for a detector.

    Parameters
    ----------
    name : str
        Registered backend name (``"haar"``).
    cascade : str
        Cascade file, a name in ``cv2.data.haarcascades`` or a path.
    scale_factor : float
        Pyramid step of ``detectMultiScale``.
    min_neighbors : int
        0 = raw, ungrouped detections (the original toolbox).
    min_size, max_size : int
        Box side limits in pixels of the searched image; 0 means none.
    """

    name: str = "haar"
    cascade: str = DEFAULT_CASCADE
    scale_factor: float = PAPER_SCALE_FACTOR
    min_neighbors: int = 0
    min_size: int = 0
    max_size: int = 0
    extra: dict = field(default_factory=dict, compare=False)

    def build(self) -> Detector:
        """A new detector instance (one per thread)."""
        try:
            factory = _REGISTRY[self.name]
        except KeyError:
            raise ValueError(
                f"unknown detector {self.name!r}; known: {sorted(_REGISTRY)}"
            ) from None
        return factory(self)

    def describe(self) -> dict:
        """JSON-ready parameters, with the cascade file's SHA-256 for provenance."""
        d = asdict(self)
        if self.name == "haar":
            d["cascade_sha256"] = hashlib.sha256(resolve_cascade(self.cascade).read_bytes()).hexdigest()
        else:  # the cascade's own parameters mean nothing to another backend
            for k in ("cascade", "scale_factor", "min_neighbors"):
                d.pop(k)
        return d


_REGISTRY: dict[str, Callable[[DetectorSpec], Detector]] = {}


def register_detector(name: str, factory: Callable[[DetectorSpec], Detector]) -> None:
    """Make a backend available as ``DetectorSpec(name=name)``."""
    _REGISTRY[name] = factory


def available_detectors() -> list[str]:
    """Names of the registered backends."""
    return sorted(_REGISTRY)


def resolve_cascade(cascade: str) -> Path:
    """The cascade file: a path as given, or a name in OpenCV's bundled data."""
    p = Path(cascade)
    if not p.is_file():
        p = Path(cv2.data.haarcascades) / cascade
    if not p.is_file():
        raise FileNotFoundError(f"cascade {cascade!r} not found (nor in {cv2.data.haarcascades})")
    return p


class HaarCascade:
    """OpenCV Viola-Jones cascade, raw detections (``minNeighbors=0``) by default.

    Examples
    --------
    >>> det = HaarCascade(DetectorSpec())
    >>> det.detect(np.zeros((40, 40), np.uint8)).shape
    (0, 4)
    """

    def __init__(self, spec: DetectorSpec) -> None:
        path = resolve_cascade(spec.cascade)
        self._cascade = cv2.CascadeClassifier(str(path))
        if self._cascade.empty():
            raise ValueError(f"OpenCV could not load cascade {path}")
        self.spec = spec
        w, h = self._cascade.getOriginalWindowSize()
        self.window = (int(w), int(h))

    def detect(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> np.ndarray:
        """Raw boxes ``(m, 4) int32`` on ``gray`` ``(H, W) uint8`` (see :class:`Detector`)."""
        gray = check_gray(gray)
        lo = max(min_size, self.spec.min_size)
        hi = max_size if max_size else self.spec.max_size
        if self.spec.max_size:
            hi = min(hi, self.spec.max_size)
        h, w = gray.shape
        if h < self.window[1] or w < self.window[0] or (hi and hi < max(self.window)):
            return np.zeros((0, 4), np.int32)
        boxes = self._cascade.detectMultiScale(
            gray,
            scaleFactor=self.spec.scale_factor,
            minNeighbors=self.spec.min_neighbors,
            minSize=(lo, lo),
            maxSize=(hi, hi) if hi else (0, 0),
        )
        return np.asarray(boxes, np.int32).reshape(-1, 4)

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Raw boxes ``(m, 4) int32`` and scores ``(m,)`` (all 1: raw cascade hits are votes)."""
        boxes = self.detect(gray, min_size, max_size)
        return boxes, np.ones(len(boxes))


register_detector("haar", HaarCascade)


CNN_CONFIDENCE = 0.3
"""Default score threshold of the CNN backend (libfacedetection's scores are 0..1)."""
CNN_MIN_FACE = 10
"""libfacedetection's smallest face, in pixels (its anchors start at 10 px)."""


class YuFaceCNN:
    """libfacedetection's CNN (the ``yuface`` wheel, model compiled in; optional extra
    ``pip install .[cnn]``) as a backend: few boxes, each with a confidence in [0, 1].

    The spec's ``extra["confidence"]`` sets the score threshold (default
    :data:`CNN_CONFIDENCE`). The eye's observation alphabet bins the scores
    (:mod:`service.eye.symbols`), so a low threshold gives weak evidence, not a verdict.
    """

    def __init__(self, spec: DetectorSpec) -> None:
        try:
            import yuface
        except ImportError as e:  # pragma: no cover - depends on the extra
            raise ValueError("the 'cnn' detector needs the optional extra: pip install '.[cnn]'") from e
        self._detect = yuface.detect
        # yuface warns on every image over ~1 MP that detection "may degrade"; the
        # full-image baseline runs it on such images on purpose, once per call
        warnings.filterwarnings("ignore", message=r"Image size .* is too large", category=UserWarning, module="yuface")
        self.spec = spec
        self.confidence = float(spec.extra.get("confidence", CNN_CONFIDENCE))
        self.window = (CNN_MIN_FACE, CNN_MIN_FACE)
        self.min_votes = 1  # one box per face: the full-image baseline's face rule

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Boxes ``(m, 4) int32`` on ``gray`` ``(H, W) uint8`` and their scores ``(m,)``."""
        gray = check_gray(gray)
        if min(gray.shape) < self.window[0]:
            return np.zeros((0, 4), np.int32), np.zeros(0)
        confs, boxes, _ = self._detect(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR), self.confidence)
        boxes = np.asarray(boxes, np.int32).reshape(-1, 4)
        scores = np.asarray(confs, float).reshape(-1) / 100.0  # yuface reports percent
        side = np.maximum(boxes[:, 2], boxes[:, 3])
        lo = max(min_size, self.spec.min_size)
        hi = max_size or self.spec.max_size
        keep = side >= lo
        if hi:
            keep &= side <= hi
        return boxes[keep], scores[keep]

    def detect(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> np.ndarray:
        """Boxes ``(m, 4) int32`` on ``gray`` ``(H, W) uint8`` (see :class:`Detector`)."""
        return self.detect_scored(gray, min_size, max_size)[0]


register_detector("cnn", YuFaceCNN)


class PerThreadDetector:
    """One detector per thread, built lazily from a spec (cascades are not thread-safe)."""

    def __init__(self, spec: DetectorSpec) -> None:
        self.spec = spec
        self._local = threading.local()

    def get(self) -> Detector:
        """This thread's detector."""
        det = getattr(self._local, "detector", None)
        if det is None:
            det = self._local.detector = self.spec.build()
        return det
