"""Detector backends: a grayscale image in, raw candidate boxes with scores out.

The digital eye treats the detector as a black box (Section V-B); its raw, ungrouped
boxes are the observations. Each backend is one :class:`DetectorSpec` subclass -- its
typed parameters are the dataclass fields, everything else about it (name, voting rule,
whether a request may set a pyramid step, its shipped model, its install hint) class
variables -- whose :meth:`~DetectorSpec.build` makes the :class:`Detector`. The backends
the project ships are listed in :mod:`service.eye.backends`. Detector objects are not
thread-safe (OpenCV's ``CascadeClassifier`` is not): build one per thread, e.g. with
:class:`PerThreadDetector`.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np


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


def no_boxes() -> tuple[np.ndarray, np.ndarray]:
    """``(0, 4) int32`` boxes and ``(0,)`` scores: a detector's empty answer."""
    return np.zeros((0, 4), np.int32), np.zeros(0)


class Detector(Protocol):
    """A face detector backend, built by its :class:`DetectorSpec`."""

    window: tuple[int, int]
    """Smallest face (w, h) in pixels the detector can report."""
    min_votes: int
    """Boxes a grid cell needs for the full-image scan to call it a face (the voting rule)."""

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Raw candidate boxes and their scores.

        Parameters
        ----------
        gray : (H, W) uint8
        min_size, max_size : int
            Box side limits in pixels of ``gray``; 0 means none.

        Returns
        -------
        boxes : (m, 4) int32
            ``(x, y, w, h)`` in pixels of ``gray``.
        scores : (m,) float64
            Confidences in [0, 1] (1 for every box of a detector without scores).
        """
        ...


@dataclass(frozen=True)
class DetectorSpec:
    """Which backend and with which parameters: the one source of truth for a detector.

    A base class: each backend subclasses it with its own fields and class variables.

    Parameters
    ----------
    min_size, max_size : int
        Box side limits in pixels of the searched image; 0 means none.
    """

    name: ClassVar[str] = ""
    """The backend's name (``haar``, ``cnn``): what requests and model files call it."""
    takes_scale_factor: ClassVar[bool] = False
    """Whether it has an image pyramid whose step (``scale_factor``) a request may set."""
    default_model: ClassVar[str | None] = None
    """The shipped model folder under ``models/`` (``None``: none is shipped)."""
    model_dir_setting: ClassVar[str | None] = None
    """The :class:`~service.settings.Settings` field naming its model folder."""
    install_hint: ClassVar[str | None] = None
    """How to install what it needs, when that is not a core dependency."""

    min_size: int = 0
    max_size: int = 0

    def build(self) -> Detector:
        """A new detector instance (one per thread)."""
        raise NotImplementedError(f"{type(self).__name__} builds no detector")

    @classmethod
    def unavailable(cls) -> str | None:
        """Why this backend cannot run in this environment (with :attr:`install_hint`),
        or ``None`` if it can."""
        return None

    def describe(self) -> dict[str, Any]:
        """JSON-ready parameters (the ``detector`` block of ``model.json``)."""
        return {"name": self.name, **dataclasses.asdict(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "DetectorSpec":
        """The spec :meth:`describe` wrote; missing fields take their defaults.

        Raises
        ------
        ValueError
            For a field this backend does not have.
        """
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - fields - {"name", *cls._recorded_only()})
        if unknown:
            raise ValueError(f"unknown {cls.name} detector parameter(s) {unknown}; known: {sorted(fields)}")
        return cls(**{k: v for k, v in d.items() if k in fields})

    @classmethod
    def _recorded_only(cls) -> tuple[str, ...]:
        """Keys :meth:`describe` writes for provenance that are not parameters."""
        return ()

    def with_scale_factor(self, scale_factor: float) -> "DetectorSpec":
        """This spec with another pyramid step.

        Raises
        ------
        ValueError
            If the backend has no pyramid (:attr:`takes_scale_factor` is false).
        """
        if not self.takes_scale_factor:
            raise ValueError(f"the {self.name} detector has no pyramid step (scale_factor)")
        return dataclasses.replace(self, scale_factor=float(scale_factor))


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
