"""The API's handle on the engine: the loaded models, per-thread detectors, a bounded executor.

Nothing here knows the math: :class:`Engine` only holds one model and the engine's entry
points (so tests can inject another), :class:`DetectorPool` hands each search thread its
own detector for a spec, :class:`Backend` pairs the two for one served detector backend
(``haar``, ``cnn``; :func:`load_backends` decides which are served), and
:class:`SearchRunner` runs CPU work off the event loop on a fixed-size thread pool with a
cap on work in flight.
"""

from __future__ import annotations

import asyncio
import dataclasses
import importlib
import threading
from collections import OrderedDict
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, TypeVar

import numpy as np

from ..eye.detectors import Detector, DetectorSpec, PerThreadDetector
from ..eye.fovea import REDUCTIONS
from ..eye.images import ReducedImage
from ..eye.results import SearchOptions, SearchResult
from ..settings import DETECTOR_NAMES, ENV_PREFIX, Settings
from .errors import ApiError

T = TypeVar("T")

CNN_EXTRA = "pip install 'digital-eye[cnn]'"
"""How to install the optional CNN backend (the ``yuface`` wheel)."""
SCALE_FACTOR_DETECTORS = frozenset({"haar"})
"""Backends with an image pyramid whose step (``scale_factor``) a request may set."""
MODEL_DIR_SETTING = {"haar": "model_dir", "cnn": "cnn_model_dir"}
"""The setting naming each backend's model folder."""


@dataclass(frozen=True)
class Engine:
    """A loaded model and the engine functions that use it.

    Attributes
    ----------
    model : EyeModel
    search : callable
        ``search(gray, model, detector, options) -> SearchResult``; ``gray`` may be a
        :class:`~service.eye.images.ReducedImage` (only when :meth:`decode_reduction` > 1).
    full_scan : callable
        ``full_scan(gray, model, detector, max_faces=1) -> SearchResult``.
    reconstruct : callable
        ``reconstruct(gray, model, result) -> (H, W) uint8``.
    """

    model: Any
    search: Callable[..., SearchResult]
    full_scan: Callable[..., SearchResult]
    reconstruct: Callable[..., np.ndarray]

    @classmethod
    def from_model(cls, model: Any) -> "Engine":
        """The real engine around an :class:`~service.eye.model.EyeModel`."""
        from ..eye.baseline import full_scan
        from ..eye.fovea import reconstruct
        from ..eye.search import search

        return cls(model=model, search=search, full_scan=full_scan, reconstruct=reconstruct)

    @classmethod
    def load(cls, model_dir: Path | None = None, detector: str = "haar") -> "Engine":
        """Load a model folder (default: the shipped model of ``detector``,
        :func:`~service.eye.model.default_model_dir`)."""
        from ..eye.model import EyeModel, default_model_dir

        return cls.from_model(EyeModel.load(model_dir or default_model_dir(detector)))

    @property
    def detector_name(self) -> str:
        """The backend the model was fitted for (``haar``, ``cnn``)."""
        return str(getattr(self.model.detector, "name", "haar"))

    def decode_reduction(self, width: int, height: int, window: tuple[int, int]) -> int:
        """The coarsest JPEG reduction (1, 2, 4, 8) the model's fovea plan can search an
        image of this full-resolution size at, for a detector of this ``window``
        (:attr:`~service.eye.fovea.FoveaPlan.reduction`); 1 for a model that has no plan
        (an injected fake) or no plan for this size (the search then says why)."""
        plan = getattr(self.model, "plan", None)
        if plan is None:
            return 1
        try:
            k = int(plan(width, height, window).reduction)
        except ValueError:
            return 1
        return k if k in REDUCTIONS else 1


class DetectorPool:
    """This thread's detector for the model's spec or a variant of it, bounded LRU.

    A request's ``scale_factor`` is ``dataclasses.replace(spec, scale_factor=x)``; one
    :class:`~service.eye.detectors.PerThreadDetector` is kept per distinct spec, at most
    ``capacity`` of them (the model's own spec is never evicted).

    Parameters
    ----------
    base : DetectorSpec
        The model's detector.
    capacity : int
        Variant specs kept besides the base.
    """

    def __init__(self, base: DetectorSpec, capacity: int = 8) -> None:
        self.base = base
        self.capacity = capacity
        self._base = PerThreadDetector(base)
        self._variants: OrderedDict[DetectorSpec, PerThreadDetector] = OrderedDict()
        self._lock = threading.Lock()

    def spec_for(self, scale_factor: float | None) -> DetectorSpec:
        """The spec a request asks for."""
        if scale_factor is None or scale_factor == self.base.scale_factor:
            return self.base
        return dataclasses.replace(self.base, scale_factor=float(scale_factor))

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
class Backend:
    """One served detector backend: its model (in an :class:`Engine`) and its detectors.

    Attributes
    ----------
    name : str
        ``haar`` or ``cnn``.
    engine : Engine
    detectors : DetectorPool
    """

    name: str
    engine: Engine
    detectors: DetectorPool

    @property
    def model(self) -> Any:
        return self.engine.model

    @property
    def accepts_scale_factor(self) -> bool:
        """Whether a request may set the detector's pyramid step."""
        return self.name in SCALE_FACTOR_DETECTORS


@dataclass(frozen=True)
class Backends:
    """The backends a worker serves, its default, and why the others are not served.

    Attributes
    ----------
    served : dict
        ``name -> Backend``, in the order of :data:`~service.settings.DETECTOR_NAMES`.
    default : str
        The backend of requests that name none.
    unavailable : dict
        ``name -> reason`` for every known backend that is not served; the reason says
        how to enable it.
    """

    served: Mapping[str, Backend]
    default: str
    unavailable: Mapping[str, str]

    def get(self, name: str | None) -> Backend:
        """The backend a request asks for (``None`` = the default).

        Raises
        ------
        ApiError
            422 ``detector_unavailable`` when ``name`` is not served here.
        """
        name = name or self.default
        backend = self.served.get(name)
        if backend is None:
            reason = self.unavailable.get(name, f"the {name!r} detector is not served here")
            raise ApiError(
                422,
                "detector_unavailable",
                f"detector={name} is not available: {reason}. Served: {', '.join(self.served)}.",
            )
        return backend


def cnn_import_problem() -> str | None:
    """Why the ``cnn`` backend cannot run in this environment, or ``None`` if it can."""
    try:
        importlib.import_module("yuface")
    except ImportError:
        return (
            "the 'cnn' detector needs the optional extra, not installed on this server "
            f"({CNN_EXTRA}, the yuface package)"
        )
    return None


def load_backends(
    settings: Settings,
    engines: Mapping[str, Engine] | None = None,
    capacity: int = 8,
) -> Backends:
    """Decide which backends to serve and load each one's model once.

    With ``engines`` (injected by tests) those are the candidates; otherwise each
    backend's model is read from its folder (``model_dir`` for haar, ``cnn_model_dir``
    for cnn, the shipped ones when unset). ``DIGITAL_EYE_DETECTORS=auto`` serves haar and,
    if its extra is installed and its model loads, cnn; naming backends requires them.

    Parameters
    ----------
    settings : Settings
    engines : dict, optional
        ``name -> Engine``.
    capacity : int
        Variant detector specs kept per backend (:class:`DetectorPool`).

    Raises
    ------
    RuntimeError
        If a required backend (named in ``detectors``, haar under ``auto``, or the
        default detector) cannot be served; the message says why.
    """
    requested = settings.requested_detectors()
    wanted = requested or DETECTOR_NAMES
    optional = set() if requested else {"cnn"}
    served: dict[str, Backend] = {}
    unavailable: dict[str, str] = {}
    for name in DETECTOR_NAMES:
        if name not in wanted:
            unavailable[name] = (
                f"the operator disabled it ({ENV_PREFIX}DETECTORS={','.join(wanted)}; "
                f"{ENV_PREFIX}DETECTORS=auto or one naming {name} enables it)"
            )
            continue
        try:
            engine = _engine_for(name, settings, engines)
        except Exception as e:  # noqa: BLE001 - reported, or raised for a required backend
            if name not in optional:
                raise RuntimeError(f"cannot serve the {name!r} detector: {e}") from e
            unavailable[name] = str(e)
            continue
        served[name] = Backend(name, engine, DetectorPool(engine.model.detector, capacity))
    if settings.default_detector not in served:
        raise RuntimeError(
            f"the default detector {settings.default_detector!r} ({ENV_PREFIX}DEFAULT_DETECTOR) "
            f"cannot be served: {unavailable.get(settings.default_detector, 'not loaded')}"
        )
    return Backends(served=served, default=settings.default_detector, unavailable=unavailable)


def _engine_for(name: str, settings: Settings, engines: Mapping[str, Engine] | None) -> Engine:
    """The engine of backend ``name``: injected, or loaded from its model folder."""
    if engines is not None:
        if name not in engines:
            raise LookupError(f"no engine for the {name!r} detector was given to this app")
        return engines[name]
    if name == "cnn":
        problem = cnn_import_problem()
        if problem:
            raise LookupError(problem)
    from ..eye.model import default_model_dir

    variable = ENV_PREFIX + MODEL_DIR_SETTING[name].upper()
    folder = getattr(settings, MODEL_DIR_SETTING[name]) or default_model_dir(name)
    try:
        engine = Engine.load(folder)
    except Exception as e:  # noqa: BLE001 - any unreadable model: say which and where
        raise ValueError(f"its model did not load: {e} ({variable} names its folder)") from e
    fitted = engine.detector_name
    if fitted != name:
        hint = ""
        if fitted in MODEL_DIR_SETTING:
            hint = f" (a {fitted} model goes in {ENV_PREFIX}{MODEL_DIR_SETTING[fitted].upper()})"
        raise ValueError(
            f"the model at {folder} was fitted for the {fitted!r} detector, not {name!r}; "
            f"{variable} must name a {name} model{hint}"
        )
    return engine


def run_search(
    engine: Engine,
    detectors: DetectorPool,
    gray: np.ndarray | ReducedImage,
    method: str,
    options: SearchOptions,
    scale_factor: float | None = None,
) -> SearchResult:
    """One search with this thread's detector: ``method`` ``"mipomdp"`` or ``"full"``
    (``full`` needs the full-resolution ``(H, W)`` array; ``mipomdp`` also takes a
    :class:`~service.eye.images.ReducedImage`)."""
    detector = detectors.get(scale_factor)
    if method == "full":
        return engine.full_scan(gray, engine.model, detector, max_faces=options.max_faces)
    return engine.search(gray, engine.model, detector, options)


class SearchRunner:
    """Runs blocking work on a fixed executor, admitting at most ``max_pending`` at once.

    Admission is counted on the event loop (no lock needed) and released when the
    *thread* finishes, not when the caller gives up, so timed-out work still counts
    until it really stops.

    Parameters
    ----------
    executor : Executor
        The worker's search threads.
    max_pending : int
        Jobs running or queued; more answer 503 ``busy`` at once.
    timeout_s : float
        Longest wait for one job (504 ``timeout``).
    """

    def __init__(self, executor: Executor, max_pending: int, timeout_s: float) -> None:
        self.executor = executor
        self.max_pending = max_pending
        self.timeout_s = timeout_s
        self.pending = 0

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` on the executor; raises ``ApiError`` 503/504 when full / too slow."""
        if self.pending >= self.max_pending:
            raise ApiError(
                503,
                "busy",
                f"{self.pending} searches in flight (limit {self.max_pending}); retry shortly",
                headers={"Retry-After": "1"},
            )
        loop = asyncio.get_running_loop()
        self.pending += 1
        fut = loop.run_in_executor(self.executor, fn, *args)
        fut.add_done_callback(self._release)
        try:
            return await asyncio.wait_for(asyncio.shield(fut), self.timeout_s)
        except asyncio.TimeoutError:
            raise ApiError(
                504, "timeout", f"the search did not finish within {self.timeout_s:g} s"
            ) from None

    def _release(self, fut: asyncio.Future) -> None:
        self.pending -= 1
        if not fut.cancelled():
            fut.exception()  # retrieved: no "never retrieved" warning after a timeout
