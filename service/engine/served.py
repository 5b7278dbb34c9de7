"""Which detector backends a worker serves, loaded once, and their start-up self-test.

:func:`load_backends` reads the settings (``DIGITAL_EYE_DETECTORS``, each backend's model
folder) and loads one :class:`~service.engine.backend.Backend` per served detector;
:class:`ServedBackends` answers "which backend does this request get?".
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from PIL import Image

from ..eye.backends import BACKENDS, DETECTOR_NAMES
from ..eye.model import default_model_dir
from ..eye.results import METHODS, SearchOptions, SearchResult
from ..settings import ENV_PREFIX, Settings
from .backend import Backend, SearchRequest

SELF_TEST_SIZE = (96, 128)
"""(H, W) of the synthetic image searched at start-up before a worker turns ready."""
SELF_TEST_FIXATIONS = 2
"""Fixations of the self-test's foveated search (enough to run every step once)."""


class BackendUnavailable(LookupError):
    """The requested detector backend is not served here; the message says how to enable it."""


@dataclass(frozen=True)
class ServedBackends:
    """The backends a worker serves, its default, and why the others are not served.

    Attributes
    ----------
    served : dict
        ``name -> Backend``, in the order of :data:`~service.eye.backends.DETECTOR_NAMES`.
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
        BackendUnavailable
            When ``name`` is not served here.
        """
        name = name or self.default
        backend = self.served.get(name)
        if backend is None:
            reason = self.unavailable.get(name, f"the {name!r} detector is not served here")
            raise BackendUnavailable(
                f"detector={name} is not available: {reason}. Served: {', '.join(self.served)}."
            )
        return backend


def accepts_scale_factor(detector: str) -> bool:
    """Whether a request may set the pyramid step of the backend served as ``detector``."""
    return BACKENDS[detector].takes_scale_factor


def model_dir_variable(detector: str) -> str:
    """The environment variable naming backend ``detector``'s model folder."""
    return ENV_PREFIX + str(BACKENDS[detector].model_dir_setting).upper()


def model_folder(detector: str, settings: Settings):
    """Backend ``detector``'s model folder: its setting, else the shipped model."""
    return getattr(settings, str(BACKENDS[detector].model_dir_setting)) or default_model_dir(detector)


def load_backends(settings: Settings, backends: Mapping[str, Backend] | None = None) -> ServedBackends:
    """Decide which backends to serve and load each one's model once.

    With ``backends`` (given by tests) those are the candidates; otherwise each
    backend's model is read from its folder (``model_dir`` for haar, ``cnn_model_dir``
    for cnn, the shipped ones when unset). ``DIGITAL_EYE_DETECTORS=auto`` serves haar and,
    if its extra is installed and its model loads, cnn; naming backends requires them.

    Parameters
    ----------
    settings : Settings
    backends : dict, optional
        ``name -> Backend``.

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
            served[name] = _backend_for(name, settings, backends)
        except Exception as e:  # noqa: BLE001 - reported, or raised for a required backend
            if name not in optional:
                raise RuntimeError(f"cannot serve the {name!r} detector: {e}") from e
            unavailable[name] = str(e)
    if settings.default_detector not in served:
        raise RuntimeError(
            f"the default detector {settings.default_detector!r} ({ENV_PREFIX}DEFAULT_DETECTOR) "
            f"cannot be served: {unavailable.get(settings.default_detector, 'not loaded')}"
        )
    return ServedBackends(served=served, default=settings.default_detector, unavailable=unavailable)


def _backend_for(name: str, settings: Settings, backends: Mapping[str, Backend] | None) -> Backend:
    """The backend ``name``: given, or loaded from its model folder."""
    if backends is not None:
        if name not in backends:
            raise LookupError(f"no backend for the {name!r} detector was given to this app")
        return backends[name]
    problem = BACKENDS[name].unavailable()
    if problem:
        raise LookupError(problem)
    variable = model_dir_variable(name)
    folder = model_folder(name, settings)
    try:
        backend = Backend.load(folder, settings.detector_cache)
    except Exception as e:  # noqa: BLE001 - any unreadable model: say which and where
        raise ValueError(f"its model did not load: {e} ({variable} names its folder)") from e
    fitted = backend.name
    if fitted != name:
        hint = ""
        if fitted in BACKENDS:
            hint = f" (a {fitted} model goes in {model_dir_variable(fitted)})"
        raise ValueError(
            f"the model at {folder} was fitted for the {fitted!r} detector, not {name!r}; "
            f"{variable} must name a {name} model{hint}"
        )
    return backend


def self_test(backend: Backend) -> float:
    """Decode a synthetic image (PNG and JPEG) and answer it with every method, through
    the front door; return the time taken, ms.

    Raises
    ------
    RuntimeError
        If an answer is not a well-formed :class:`~service.eye.results.SearchResult`.
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    pixels = rng.integers(0, 256, SELF_TEST_SIZE, dtype=np.uint8)
    h, w = SELF_TEST_SIZE
    options = SearchOptions(max_fixations=SELF_TEST_FIXATIONS)
    for fmt in ("PNG", "JPEG"):  # also warms up the decoders' plugins
        buf = io.BytesIO()
        Image.fromarray(pixels).save(buf, fmt)
        for method in METHODS:
            result = backend.answer(buf.getvalue(), SearchRequest(method, options)).result
            if not isinstance(result, SearchResult) or tuple(result.image_size) != (w, h):
                raise RuntimeError(f"self-test: {method} search of a {fmt} returned {result!r}")
    return (time.perf_counter() - t0) * 1000.0
