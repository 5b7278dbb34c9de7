"""One image file to one JSON line, in the HTTP answer's schema.

A worker process loads its backend once (:func:`backend_for`) and then answers file after
file; nothing here raises for a bad image: every failure becomes that image's error line.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..api.schemas import DetectResponse, ImageInfo, ModelRef, Timings
from ..engine.backend import Backend, SearchRequest
from ..engine.decode import DecodeError, ImageLimits
from ..eye.detectors import ImageError

log = logging.getLogger("service.batch")

READ_ERROR = "read_error"
"""The file could not be read (gone, unreadable): the code of its error line."""
INVALID_IMAGE = "invalid_image"
"""The engine refused the decoded image (e.g. too small for its grid)."""
INTERNAL_ERROR = "internal_error"
"""Anything unexpected: logged with its traceback by the worker, one line for the image."""
WORKER_LOST = "worker_lost"
"""The engine lost the task of this image (its worker died more often than it retries)."""


@dataclass(frozen=True)
class BatchSpec:
    """What every image of a batch is asked (sent once to each worker process).

    Parameters
    ----------
    model_dir : str
        The model folder, as the workers see it.
    request : SearchRequest
        Method and options; ``options.trace`` keeps the fixation trace in the lines
        (``fixations: []`` otherwise, as the API answers with ``trace=false``).
    limits : ImageLimits
        The service's limits (``DIGITAL_EYE_*`` settings), so a line equals ``POST /v1/detect``'s answer.
    """

    model_dir: str
    request: SearchRequest = field(default_factory=SearchRequest)
    limits: ImageLimits = field(default_factory=ImageLimits)


_BACKENDS: dict[str, Backend] = {}
"""This process's loaded backends, by model folder."""


def backend_for(spec: BatchSpec) -> Backend:
    """The backend of ``spec.model_dir``, loaded at the first call in this process."""
    backend = _BACKENDS.get(spec.model_dir)
    if backend is None:
        backend = _BACKENDS[spec.model_dir] = Backend.load(spec.model_dir)
    return backend


def model_ref(backend: Backend) -> ModelRef:
    return ModelRef(name=backend.model.name, version=backend.model.answers_version, detector=backend.name)


def error_line(path: str, code: str, message: str) -> dict:
    """The line of an image that failed: its path and the API's error object."""
    return {"path": path, "error": {"code": code, "message": message}}


def detect_file(spec: BatchSpec, path: str) -> dict:
    """The JSON line of one image file: ``{"path", **DetectResponse}`` or an error line."""
    t0 = time.perf_counter()
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        return error_line(path, READ_ERROR, f"cannot read {path}: {exc.strerror or exc}")
    backend = backend_for(spec)
    try:
        answer = backend.answer(data, spec.request, spec.limits)
    except DecodeError as exc:
        return error_line(path, exc.code, exc.message)
    except ImageError as exc:
        return error_line(path, INVALID_IMAGE, str(exc))
    except Exception as exc:  # never lose the batch, never skip the image silently
        log.exception("unexpected error on %s", path)
        return error_line(path, INTERNAL_ERROR, f"{type(exc).__name__}: {exc}")
    img = answer.image
    body = DetectResponse.from_engine(
        answer.result,
        ImageInfo(width=img.width, height=img.height, format=img.format, frames=img.frames,
                  orientation=img.orientation),
        Timings(decode_ms=answer.decode_ms, search_ms=answer.search_ms,
                total_ms=(time.perf_counter() - t0) * 1000.0),
        model_ref(backend),
        decode_reduction=img.reduction,
    )
    return {"path": path, **body.model_dump(mode="json")}


def detect_files(spec: BatchSpec, paths: list[str]) -> list[dict]:
    """:func:`detect_file` over a chunk of paths (one task of an engine)."""
    return [detect_file(spec, p) for p in paths]
