"""The detection routes (/v1): what is served, find faces, draw the search.

Routes are thin: :func:`~service.api.upload.read_upload` gets the bytes and the options,
one job on the search executor asks the backend's front door
(:meth:`~service.engine.backend.Backend.answer`) and, for /visualize, draws; the result
dataclasses are converted to the pydantic models of :mod:`service.api.schemas`.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from functools import partial
from typing import Annotated, Any, Collection

import cv2
import fastapi
import numpy as np
import PIL
import pydantic
from fastapi import APIRouter, Depends, Request, Query, Response

from .. import __version__
from ..engine.backend import Answer, Backend, SearchRequest
from ..eye.reconstruct import reconstruct
from ..eye.results import METHODS, MIPOMDP, POLICIES
from .dependencies import get_state, require_api_key
from .errors import ApiError
from .hints import face_hint
from .options import check_applicable, query_options, search_options
from .openapi import error_responses, query_parameters, request_body
from .schemas import (
    DetectParams,
    DetectResponse,
    ImageInfo,
    Info,
    ModelRef,
    ServedDetector,
    Timings,
    VisualizeParams,
)
from .state import ServiceState
from .upload import read_upload
from .visualize import render_png


def select_backend(params: DetectParams, state: ServiceState, query: Collection[str] = ()) -> tuple[str, Backend]:
    """The detector backend a request asks for (its served name and the backend), after
    :func:`check_applicable`.

    Raises
    ------
    BackendUnavailable
        For a backend this server does not serve (422 ``detector_unavailable``; the
        message says how to enable it).
    ApiError
        422 ``option_not_applicable`` (see :func:`check_applicable`).
    """
    name = params.detector or state.backends.default
    backend = state.backends.get(name)
    check_applicable(params, name, query)
    return name, backend


# --------------------------------------------------------------------------- the job


@dataclass(frozen=True)
class DetectJob:
    """What one job on the search executor returns: the engine's answer, the served name of
    the backend that gave it, and the drawing (for /visualize)."""

    answer: Answer
    detector: str
    png: bytes | None = None


def detect_job(
    state: ServiceState,
    detector: str,
    backend: Backend,
    data: bytes,
    request: SearchRequest,
    draw: bool = False,
    reconstruction: bool = False,
) -> DetectJob:
    """Decode, search with ``backend`` and (optionally) draw: the blocking part of a request.

    The backend decides the decode (a JPEG at the reduction its fovea plan allows, when
    the request never needs full resolution); drawing decodes in full and in colour.
    """
    answer = backend.answer(data, request, state.limits, keep_color=draw)
    png = None
    if draw:
        rec = None
        result = answer.result
        if reconstruction and request.method == MIPOMDP and result.fixations:
            rec = reconstruct(answer.image.gray, backend.model, result)
        png = render_png(answer.image.rgb, result, rec, state.settings.visualize_max_side)
    return DetectJob(answer, detector, png)


async def _run(request: Request, state: ServiceState, params: DetectParams, draw: bool) -> tuple[DetectJob, float]:
    start = time.perf_counter()
    data, params = await read_upload(request, params)
    return await search_image(state, data, params, draw, request.query_params), start


async def search_image(
    state: ServiceState, data: bytes, params: DetectParams, draw: bool = False, query: Collection[str] = ()
) -> DetectJob:
    """One image's search on the search threads, counted in the metrics: the path of
    every image, of ``/v1/detect``, ``/v1/detect/visualize`` and each of a batch."""
    detector, backend = select_backend(params, state, query)
    options = search_options(params, state, force_trace=draw, query=query)
    job = partial(
        detect_job,
        state,
        detector,
        backend,
        data,
        SearchRequest(params.method, options, params.scale_factor, face_hint(params, backend)),
        draw,
        bool(getattr(params, "reconstruction", False)),
    )
    with state.metrics.in_flight.track_inprogress():
        out = await state.runner.run(job)
    a = out.answer
    r = a.result
    state.metrics.observe_search(
        params.method, a.decode_ms / 1000.0, a.search_ms / 1000.0, r.n_fixations, len(r.faces),
        r.detector_pixels, a.image.width * a.image.height, detector=detector,
    )
    return out


def detect_response(out: DetectJob, start: float, state: ServiceState) -> DetectResponse:
    """The answer of ``/v1/detect`` for a finished job (``start``: when the request
    reached the route, for ``timings.total_ms``)."""
    a = out.answer
    img = a.image
    return DetectResponse.from_engine(
        a.result,
        ImageInfo(width=img.width, height=img.height, format=img.format, frames=img.frames,
                  orientation=img.orientation),
        Timings(decode_ms=a.decode_ms, search_ms=a.search_ms,
                total_ms=(time.perf_counter() - start) * 1000.0),
        _model_ref(state, out.detector),
        decode_reduction=img.reduction,
    )


def _model_ref(state: ServiceState, detector: str) -> ModelRef:
    model = state.backends.served[detector].model
    return ModelRef(name=model.name, version=model.answers_version, detector=detector)


def _server_timing(decode_ms: float, search_ms: float, total_ms: float) -> str:
    return f"decode;dur={decode_ms:.1f}, search;dur={search_ms:.1f}, total;dur={total_ms:.1f}"


# --------------------------------------------------------------------------- routes

v1_router = APIRouter(prefix="/v1", tags=["detection"], dependencies=[Depends(require_api_key)])


@v1_router.get("/info", response_model=Info, responses=error_responses(401, 503), summary="What is served")
async def info(state: Annotated[ServiceState, Depends(get_state)]) -> Info:
    """Model, detector, grid, limits and versions; ``model``/``detector`` are the default
    detector's, ``detectors`` lists every served one."""
    m = state.default.model
    s = state.settings
    default = state.backends.default
    detectors = {
        name: ServedDetector(
            model=ModelRef(name=b.model.name, version=b.model.answers_version, detector=name),
            detector=_describe(b.model.detector),
            default=name == default,
        )
        for name, b in state.backends.served.items()
    }
    return Info(
        model={
            "name": m.name,
            "version": m.answers_version,
            "no_face_prior": m.no_face_prior,
            "face_decision": m.face_decision,
            "fovea": m.fovea.to_dict(),
            "provenance": m.provenance,
        },
        detector=detectors[default].detector,
        detectors=detectors,
        default_detector=default,
        unavailable_detectors=dict(state.backends.unavailable),
        grid={"size": m.grid_size, "cells": m.grid_size * m.grid_size},
        limits={
            "max_body_bytes": s.max_body_bytes,
            "max_pixels": s.max_pixels,
            "min_side": s.min_side,
            "image_formats": list(s.image_formats),
            "max_fixations": s.max_fixations_limit,
            "max_faces": s.max_faces_limit,
            "default_deadline_ms": s.default_deadline_ms,
            "max_deadline_ms": s.max_deadline_ms,
            "request_timeout_s": s.request_timeout_s,
            "max_pending": s.max_pending,
            "threads": s.threads,
        },
        methods=list(METHODS),
        policies=list(POLICIES),
        versions={
            "digital_eye": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
            "opencv": cv2.__version__,
            "pillow": PIL.__version__,
            "fastapi": fastapi.__version__,
            "pydantic": pydantic.VERSION,
            **_backend_versions(state),
        },
    )


def _backend_versions(state: ServiceState) -> dict[str, str]:
    """Versions of the optional backends' packages, when served."""
    if "cnn" not in state.backends.served:
        return {}
    from importlib import metadata

    try:
        return {"yuface": metadata.version("yuface")}
    except metadata.PackageNotFoundError:
        return {}


def _describe(spec: Any) -> dict[str, Any]:
    try:
        return spec.describe()
    except Exception:  # noqa: BLE001 - a missing cascade file must not break /info
        return {"name": getattr(spec, "name", "?")}


@v1_router.post(
    "/detect",
    response_model=DetectResponse,
    responses=error_responses(400, 401, 413, 415, 422, 503, 504),
    openapi_extra={**request_body(DetectParams), **query_parameters(DetectParams)},
    summary="Find faces",
)
async def detect(
    request: Request,
    params: Annotated[DetectParams, Depends(query_options(DetectParams))],
    state: Annotated[ServiceState, Depends(get_state)],
) -> Response:
    """Find faces in an uploaded image by foveated search (or the full scan).

    No face is not an error: 200 with ``faces: []``.
    """
    out, start = await _run(request, state, params, draw=False)
    body = detect_response(out, start, state)
    t = body.timings
    # The answer is built (and validated) once, as the schema, and serialised by pydantic's
    # core straight to JSON bytes; returning a Response skips FastAPI's second validation
    # and encoding of the same model (``response_model`` stays, for the OpenAPI schema).
    return Response(
        content=body.model_dump_json(), media_type="application/json",
        headers={"Server-Timing": _server_timing(t.decode_ms, t.search_ms, t.total_ms)},
    )


@v1_router.post(
    "/detect/visualize",
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}}, "description": "The search drawn as a PNG."},
        **error_responses(400, 401, 413, 415, 422, 503, 504),
    },
    openapi_extra={**request_body(VisualizeParams), **query_parameters(VisualizeParams)},
    summary="Draw the search",
)
async def visualize(
    request: Request,
    params: Annotated[VisualizeParams, Depends(query_options(VisualizeParams))],
    state: Annotated[ServiceState, Depends(get_state)],
) -> Response:
    """The image with the fixation path, the patches and the faces drawn (PNG), with the
    foveal reconstruction -- what the eye actually saw -- beside it unless
    ``reconstruction=false``."""
    out, start = await _run(request, state, params, draw=True)
    total_ms = (time.perf_counter() - start) * 1000.0
    return Response(
        content=out.png,
        media_type="image/png",
        headers={
            "Server-Timing": _server_timing(out.answer.decode_ms, out.answer.search_ms, total_ms),
            "X-Faces": str(len(out.answer.result.faces)),
            "X-Detector": out.detector,
        },
    )
