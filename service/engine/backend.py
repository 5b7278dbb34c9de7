"""The engine's front door: one detector backend's model, detectors and decode plan.

Everything that answers "where are the faces in these bytes?" goes through a
:class:`Backend`: the HTTP API, ``digital-eye detect``, ``evaluate`` and ``benchmark``.
So a benchmark times exactly what the service runs, and identical bytes give identical
answers wherever they enter. The backend owns

- the model (:class:`~service.eye.model.EyeModel`, read-only),
- a per-thread detector pool (:class:`DetectorPool`: OpenCV's cascade is not thread-safe),
- the fovea plan per image size, computed once (:meth:`Backend.plan`), which also says
  how coarsely a JPEG may be decoded (:meth:`Backend.reduction`).

Nothing here knows HTTP; errors are the engine's own (:class:`~service.engine.decode.DecodeError`,
:class:`~service.eye.detectors.ImageError`), which the API maps to statuses.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..eye.baseline import full_scan
from ..eye.detectors import Detector, DetectorSpec, PerThreadDetector
from ..eye.fovea import FoveaPlan
from ..eye.grid import Grid
from ..eye.model import EyeModel
from ..eye.results import FULL, MIPOMDP, SearchOptions, SearchResult, check_method
from ..eye.search import search
from ..eye.detectors import ImageError
from ..eye.track_search import FaceHint, TrackSearch, search_from_hint
from ..settings import DETECTOR_CACHE_SIZE
from .decode import DecodedImage, ImageLimits, decode_image

PLAN_CACHE_SIZE = 64
"""Image sizes (with detector windows) whose fovea plan a backend keeps."""


class DetectorPool:
    """This thread's detector for the model's spec or a variant of it, bounded LRU.

    A request's ``scale_factor`` is ``spec.with_scale_factor(x)``; one
    :class:`~service.eye.detectors.PerThreadDetector` is kept per distinct spec, at most
    ``capacity`` of them (the model's own spec is never evicted).

    Parameters
    ----------
    base : DetectorSpec
        The model's detector.
    capacity : int
        Variant specs kept besides the base.
    """

    def __init__(self, base: DetectorSpec, capacity: int = DETECTOR_CACHE_SIZE) -> None:
        self.base = base
        self.capacity = capacity
        self._base = PerThreadDetector(base)
        self._variants: OrderedDict[DetectorSpec, PerThreadDetector] = OrderedDict()
        self._lock = threading.Lock()

    def spec_for(self, scale_factor: float | None) -> DetectorSpec:
        """The spec a request asks for."""
        if scale_factor is None:
            return self.base
        spec = self.base.with_scale_factor(scale_factor)
        return self.base if spec == self.base else spec

    def get(self, scale_factor: float | None = None) -> Detector:
        """This thread's detector for ``scale_factor`` (``None`` = the model's)."""
        spec = self.spec_for(scale_factor)
        if spec is self.base:
            return self._base.get()
        with self._lock:
            ptd = self._variants.get(spec)
            if ptd is None:
                ptd = self._variants[spec] = PerThreadDetector(spec)
                while len(self._variants) > self.capacity:
                    self._variants.popitem(last=False)
            else:
                self._variants.move_to_end(spec)
        return ptd.get()


@dataclass(frozen=True)
class SearchRequest:
    """What to run on one image.

    Parameters
    ----------
    method : {"mipomdp", "full"}
        The foveated search or the full-image baseline.
    options : SearchOptions
        The search's options (the full scan reads only ``max_faces``).
    scale_factor : float, optional
        A pyramid step other than the model's (backends that take one).
    hint : FaceHint, optional
        Where the face was in the previous frame (a box or cell of a previous answer): the
        foveated search starts from it, pushed through the dynamics of eq. 20, with a
        tracking look, and searches the whole image only if that look loses the face
        (:func:`~service.eye.track_search.search_from_hint`). The full scan ignores it.
    """

    method: str = MIPOMDP
    options: SearchOptions = SearchOptions()
    scale_factor: float | None = None
    hint: FaceHint | None = None

    def __post_init__(self) -> None:
        check_method(self.method)

    @property
    def may_reduce(self) -> bool:
        """Whether the image may be decoded below full resolution: only the foveated search
        without the full-image fallback never looks at more than its finest glimpse."""
        return self.method == MIPOMDP and self.options.fallback == "none"


@dataclass(frozen=True)
class Answer:
    """One image answered.

    Attributes
    ----------
    image : DecodedImage
        What was decoded (its size is the full-resolution, EXIF-oriented one).
    result : SearchResult
        Boxes and centres in pixels of ``image``'s full resolution.
    decode_ms, search_ms : float
        Wall time of decoding and of the search.
    """

    image: DecodedImage
    result: SearchResult
    decode_ms: float
    search_ms: float


class Backend:
    """One detector backend's model and detectors: bytes or pixels in, faces out.

    Parameters
    ----------
    model : EyeModel
    detector_cache : int
        Detector variants kept besides the model's own (:class:`DetectorPool`).
    decode_reduced : bool
        Decode JPEGs at the reduction the plan allows (what the service does); ``False``
        always decodes in full (for measuring what the reduction saves).

    Examples
    --------
    >>> from service.eye.model import untrained_model
    >>> backend = Backend(untrained_model())
    >>> answer = backend.answer(np.zeros((48, 64), np.uint8))
    >>> answer.result.image_size, answer.result.faces
    ((64, 48), ())
    """

    def __init__(self, model: EyeModel, detector_cache: int = DETECTOR_CACHE_SIZE, decode_reduced: bool = True) -> None:
        self.model = model
        self.decode_reduced = decode_reduced
        self.detectors = DetectorPool(model.detector, detector_cache)
        self._plan = lru_cache(maxsize=PLAN_CACHE_SIZE)(self._compute_plan)
        self._tracking: TrackSearch | None = None
        self._lock = threading.Lock()

    @classmethod
    def load(cls, folder: str | Path, detector_cache: int = DETECTOR_CACHE_SIZE) -> "Backend":
        """The backend of a model folder (:meth:`~service.eye.model.EyeModel.load`)."""
        return cls(EyeModel.load(folder), detector_cache)

    @property
    def name(self) -> str:
        """The detector backend the model was fitted for (``haar``, ``cnn``)."""
        return self.model.detector.name

    def _compute_plan(self, width: int, height: int, window: tuple[int, int]) -> FoveaPlan:
        return self.model.plan(width, height, window)

    def plan(self, width: int, height: int, window: tuple[int, int]) -> FoveaPlan:
        """The fovea over a full-resolution ``width x height`` image for a detector of this
        ``window`` (computed once per size; :func:`~service.eye.fovea.plan_fovea`).

        Raises
        ------
        ValueError
            If no plan exists for this size (e.g. an image smaller than the grid).
        """
        return self._plan(int(width), int(height), tuple(window))

    def reduction(self, width: int, height: int, request: SearchRequest = SearchRequest()) -> int:
        """The coarsest JPEG reduction (1, 2, 4, 8) ``request`` can be answered at, for an
        image of this full-resolution size (:attr:`~service.eye.fovea.FoveaPlan.reduction`;
        with a hint, also the tracking look's near the hinted face, which may render a
        small face finer than the model's glimpses); 1 when the request needs full
        resolution or no plan fits the size (the search then says why)."""
        if not request.may_reduce:
            return 1
        detector = self.detectors.get(request.scale_factor)
        try:
            if request.hint is not None:
                searches = self._track_search()
                face_px = request.hint.face_px(Grid(width, height, self.model.grid_size), searches.options)
                return searches.reduction(width, height, detector, face_px)
            return int(self.plan(width, height, detector.window).reduction)
        except ValueError:
            return 1

    def decode(
        self, data: bytes, request: SearchRequest = SearchRequest(), limits: ImageLimits = ImageLimits(),
        keep_color: bool = False,
    ) -> DecodedImage:
        """Decode ``data`` at the reduction ``request`` allows (full resolution when
        ``keep_color``: drawing needs every pixel). Raises
        :class:`~service.engine.decode.DecodeError`."""
        if keep_color or not request.may_reduce or not self.decode_reduced:
            return decode_image(data, limits, keep_color=keep_color)
        return decode_image(data, limits, reduction=lambda w, h: self.reduction(w, h, request))

    def search(self, image: DecodedImage, request: SearchRequest = SearchRequest()) -> SearchResult:
        """Run ``request`` on a decoded image with this thread's detector.

        Raises
        ------
        ImageError
            If the image cannot be searched (e.g. smaller than the grid).
        """
        detector = self.detectors.get(request.scale_factor)
        if request.method == FULL:
            return full_scan(image.gray, self.model, detector, max_faces=request.options.max_faces)
        pixels = image.reduced if image.reduction > 1 else image.gray
        try:
            plan = self.plan(image.width, image.height, detector.window)
        except ValueError:
            plan = None  # the search validates the image and says what is wrong
        if request.hint is not None and plan is not None:
            try:
                return search_from_hint(pixels, self._track_search(), detector, request.options, request.hint, plan)
            except ValueError as exc:
                raise ImageError(str(exc)) from None
        return search(pixels, self.model, detector, request.options, plan)

    def _track_search(self) -> TrackSearch:
        """The tracking searches of this model (plans cached), made on first use."""
        with self._lock:
            if self._tracking is None:
                self.model.require_per_fixation("hints")
                self._tracking = TrackSearch(self.model)
            return self._tracking

    def answer(
        self,
        image: bytes | np.ndarray,
        request: SearchRequest = SearchRequest(),
        limits: ImageLimits = ImageLimits(),
        keep_color: bool = False,
    ) -> Answer:
        """Decode (bytes) or take (a ``(H, W) uint8`` array) an image and answer ``request``.

        Parameters
        ----------
        image : bytes or (H, W) uint8
            Encoded image bytes (any accepted format) or grayscale pixels.
        request : SearchRequest
        limits : ImageLimits
            What the bytes may be (ignored for an array).
        keep_color : bool
            Also decode the RGB image (for drawing); decodes in full.

        Returns
        -------
        Answer

        Raises
        ------
        DecodeError
            For bytes that are not an acceptable image.
        ImageError
            For pixels that cannot be searched.
        """
        t0 = time.perf_counter()
        if isinstance(image, (bytes, bytearray, memoryview)):
            decoded = self.decode(bytes(image), request, limits, keep_color)
        else:
            decoded = DecodedImage.from_array(image)
        t1 = time.perf_counter()
        result = self.search(decoded, request)
        t2 = time.perf_counter()
        return Answer(decoded, result, (t1 - t0) * 1000.0, (t2 - t1) * 1000.0)
