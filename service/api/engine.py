"""The API's handle on the engine: the loaded model, per-thread detectors, a bounded executor.

Nothing here knows the math: :class:`Engine` only holds the model and the engine's entry
points (so tests can inject another), :class:`DetectorPool` hands each search thread its
own detector for a spec, and :class:`SearchRunner` runs CPU work off the event loop on a
fixed-size thread pool with a cap on work in flight.
"""

from __future__ import annotations

import asyncio
import dataclasses
import threading
from collections import OrderedDict
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np

from ..eye.detectors import Detector, DetectorSpec, PerThreadDetector
from ..eye.results import SearchOptions, SearchResult
from .errors import ApiError

T = TypeVar("T")


@dataclass(frozen=True)
class Engine:
    """A loaded model and the engine functions that use it.

    Attributes
    ----------
    model : EyeModel
    search : callable
        ``search(gray, model, detector, options) -> SearchResult``.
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
    def load(cls, model_dir: Path | None = None) -> "Engine":
        """Load a model folder (default: :func:`~service.eye.model.default_model_dir`)."""
        from ..eye.model import EyeModel, default_model_dir

        return cls.from_model(EyeModel.load(model_dir or default_model_dir()))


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


def run_search(
    engine: Engine,
    detectors: DetectorPool,
    gray: np.ndarray,
    method: str,
    options: SearchOptions,
    scale_factor: float | None = None,
) -> SearchResult:
    """One search with this thread's detector: ``method`` ``"mipomdp"`` or ``"full"``."""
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
