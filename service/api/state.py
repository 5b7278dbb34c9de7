"""What the routes use, built once per worker by the app's lifespan."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from ..engine.backend import Backend
from ..engine.decode import ImageLimits
from ..engine.served import ServedBackends
from ..settings import Settings
from .metrics import Metrics
from .runner import SearchRunner


@dataclass(frozen=True)
class ServiceState:
    """What the routes use, built once per worker by the lifespan.

    Attributes
    ----------
    settings : Settings
    backends : ServedBackends
        The served detector backends (each a model and its detectors) and the default.
    runner : SearchRunner
    metrics : Metrics
    limits : ImageLimits
    self_test_ms : dict
        Start-up self-test time per served backend, ms.
    """

    settings: Settings
    backends: ServedBackends
    runner: SearchRunner
    metrics: Metrics
    limits: ImageLimits
    self_test_ms: Mapping[str, float]

    @property
    def default(self) -> Backend:
        """The default backend."""
        return self.backends.served[self.backends.default]
