"""The HTTP routes: read the upload, validate options, run the engine off the loop, convert.

Routes are thin: :func:`read_upload` gets the bytes and the options (query parameters,
overridden by multipart form fields of the same name), one job on the search executor
decodes and searches (and draws, for /visualize), and the result dataclasses are
converted to the pydantic models of :mod:`service.api.schemas`.
"""

from __future__ import annotations

import hmac
import platform
import time
from dataclasses import dataclass
from functools import partial
from typing import Annotated, Any, TypeVar

import cv2
import fastapi
import numpy as np
import PIL
import pydantic
from fastapi import APIRouter, Depends, Query, Request, Response, Security
from fastapi.security import APIKeyHeader
from pydantic import ValidationError
from starlette.datastructures import UploadFile

from .. import __version__
from ..eye.detectors import ImageError
from ..eye.results import POLICIES, SearchOptions, SearchResult
from .app import ServiceState
from .engine import Backend, run_search
from .errors import ApiError
from .imaging import DecodedImage, Reduction, decode_image
from .schemas import (
    DetectParams,
    DetectResponse,
    ErrorResponse,
    ImageInfo,
    Info,
    ModelRef,
    ServedDetector,
    Status,
    Timings,
    VisualizeParams,
)
from .visualize import render_png

P = TypeVar("P", bound=DetectParams)

RAW_TYPES = ("application/octet-stream",)
"""Accepted besides ``image/*`` for a raw body."""
MAX_FORM_FIELDS = 32


# --------------------------------------------------------------------------- dependencies


def get_state(request: Request) -> ServiceState:
    """The worker's :class:`ServiceState`; 503 ``not_ready`` before start-up finished."""
    state = getattr(request.app.state, "service", None)
    if state is None or not request.app.state.ready:
        raise ApiError(503, "not_ready", "the model is not loaded yet", headers={"Retry-After": "1"})
    return state


_api_key_header = APIKeyHeader(
    name="X-API-Key",
    auto_error=False,
    description="Needed only when the server sets DIGITAL_EYE_API_KEY.",
)


async def require_api_key(
    request: Request, key: Annotated[str | None, Security(_api_key_header)] = None
) -> None:
    """401 ``unauthorized`` unless the key matches (when one is configured)."""
    expected = request.app.state.settings.api_key
    if expected is None:
        return
    if key is None or not hmac.compare_digest(
        key.encode("utf-8"), expected.get_secret_value().encode("utf-8")
    ):
        raise ApiError(
            401, "unauthorized", "missing or wrong X-API-Key header",
            headers={"WWW-Authenticate": "ApiKey"},
        )


# --------------------------------------------------------------------------- OpenAPI helpers


def _errors(*statuses: int) -> dict[int | str, dict[str, Any]]:
    return {s: {"model": ErrorResponse} for s in statuses}


def _request_body(params: type[DetectParams]) -> dict[str, Any]:
    """The two accepted bodies, for the OpenAPI schema (the route parses them itself)."""
    form_props = {
        "image": {"type": "string", "format": "binary", "description": "The image file."}
    }
    form_props.update(params.model_json_schema()["properties"])
    binary = {"type": "string", "format": "binary"}
    return {
        "requestBody": {
            "required": True,
            "description": "The image: a multipart field `image` (options may be further "
            "form fields, which override query parameters of the same name), or the raw "
            "file with an `image/*` (or `application/octet-stream`) Content-Type.",
            "content": {
                "multipart/form-data": {
                    "schema": {"type": "object", "properties": form_props, "required": ["image"]}
                },
                "image/*": {"schema": binary},
                "application/octet-stream": {"schema": binary},
            },
        }
    }


# --------------------------------------------------------------------------- input


async def read_upload(request: Request, params: P) -> tuple[bytes, P]:
    """The image bytes and the options merged from the query and the form.

    Raises
    ------
    ApiError
        415 for a Content-Type that is neither multipart, ``image/*`` nor octet-stream;
        422 ``missing_image`` / ``validation_error``; 413 (raised while streaming).
    """
    ctype = request.headers.get("content-type", "")
    media = ctype.split(";", 1)[0].strip().lower()
    if media == "multipart/form-data":
        form = await request.form(max_files=1, max_fields=MAX_FORM_FIELDS)
        try:
            image = form.get("image")
            if not isinstance(image, UploadFile):
                raise ApiError(422, "missing_image", "multipart body has no file field `image`")
            fields: dict[str, Any] = {}
            for name, value in form.multi_items():
                if name == "image":
                    continue
                if isinstance(value, UploadFile):
                    raise ApiError(422, "validation_error", f"form field {name!r} must not be a file")
                fields[name] = value
            data = await image.read()
        finally:
            await form.close()
        if fields:
            params = _merge(params, fields)
        return data, params
    if media.startswith("image/") or media in RAW_TYPES:
        return await request.body(), params
    if not media:
        body = await request.body()
        if not body:
            raise ApiError(422, "missing_image", "no image: the request has no body")
    raise ApiError(
        415,
        "unsupported_media_type",
        f"Content-Type {media or '(none)'!r} is not accepted: send multipart/form-data with a "
        "file field `image`, or the raw file with Content-Type image/* "
        "(curl: -F image=@face.jpg, or --data-binary @face.jpg -H 'Content-Type: image/jpeg')",
    )


def _merge(params: P, fields: dict[str, Any]) -> P:
    merged = {**params.model_dump(exclude_unset=True), **fields}
    try:
        return type(params).model_validate(merged)
    except ValidationError as e:
        details = [
            {"loc": ["form", *map(str, err["loc"])], "msg": err["msg"], "type": err["type"]}
            for err in e.errors()
        ]
        message = "; ".join(f"{'.'.join(d['loc'])}: {d['msg']}" for d in details)
        raise ApiError(422, "validation_error", message, details=details) from None


def select_backend(params: DetectParams, state: ServiceState) -> Backend:
    """The detector backend a request asks for, and a check of its detector options.

    Raises
    ------
    ApiError
        422 ``detector_unavailable`` for a backend this server does not serve (the
        message says how to enable it); 422 ``validation_error`` for ``scale_factor`` with
        a backend that has no pyramid step (``cnn``).
    """
    backend = state.backends.get(params.detector)
    if params.scale_factor is not None and not backend.accepts_scale_factor:
        raise ApiError(
            422,
            "validation_error",
            f"scale_factor applies only to the haar detector; detector={backend.name} has no "
            "pyramid step (leave scale_factor unset)",
            details=[{"loc": ["scale_factor"], "msg": f"not accepted with detector={backend.name}",
                      "type": "value_error"}],
        )
    return backend


def search_options(params: DetectParams, state: ServiceState, force_trace: bool = False) -> SearchOptions:
    """The engine's options for a request, within the server's limits (422 beyond them)."""
    s = state.settings
    if params.max_fixations > s.max_fixations_limit:
        raise ApiError(422, "validation_error", f"max_fixations must be <= {s.max_fixations_limit}")
    if params.max_faces > s.max_faces_limit:
        raise ApiError(422, "validation_error", f"max_faces must be <= {s.max_faces_limit}")
    deadline = params.deadline_ms if params.deadline_ms is not None else s.default_deadline_ms
    if deadline is not None and s.max_deadline_ms is not None and deadline > s.max_deadline_ms:
        raise ApiError(422, "validation_error", f"deadline_ms must be <= {s.max_deadline_ms:g}")
    try:
        return SearchOptions(
            policy=params.policy,
            confidence=params.confidence,
            max_fixations=params.max_fixations,
            deadline_ms=deadline,
            max_faces=params.max_faces,
            fallback=params.fallback,
            seed=params.seed,
            trace=params.trace or force_trace,
        )
    except ValueError as e:
        raise ApiError(422, "validation_error", str(e)) from None


# --------------------------------------------------------------------------- the job


@dataclass(frozen=True)
class Outcome:
    """What one job on the search executor returns."""

    image: DecodedImage
    result: SearchResult
    decode_s: float
    search_s: float
    backend: Backend
    png: bytes | None = None


def detect_job(
    state: ServiceState,
    backend: Backend,
    data: bytes,
    method: str,
    options: SearchOptions,
    scale_factor: float | None,
    draw: bool = False,
    reconstruction: bool = False,
) -> Outcome:
    """Decode, search with ``backend`` and (optionally) draw: the blocking part of a request.

    The foveated search without the full-image fallback never looks at more resolution
    than its finest glimpse renders, so a JPEG is decoded at the reduction the model's
    plan allows for its size (asked once the header is read, before any pixel is
    decoded); the full scan, ``fallback=full`` and drawing decode in full.
    """
    engine = backend.engine
    reduction: Reduction = 1
    if method == "mipomdp" and options.fallback == "none" and not draw:
        window = backend.detectors.get(scale_factor).window  # this thread's, as the search's
        reduction = partial(engine.decode_reduction, window=window)

    t0 = time.perf_counter()
    image = decode_image(data, state.limits, keep_color=draw, reduction=reduction)
    t1 = time.perf_counter()
    pixels = image.reduced if image.reduction > 1 else image.gray
    try:
        result = run_search(engine, backend.detectors, pixels, method, options, scale_factor)
    except ImageError as e:
        raise ApiError(422, "invalid_image", str(e)) from None
    t2 = time.perf_counter()
    png = None
    if draw:
        rec = None
        if reconstruction and method == "mipomdp" and result.fixations:
            rec = engine.reconstruct(image.gray, engine.model, result)
        png = render_png(image.rgb, result, rec, state.settings.visualize_max_side)
    return Outcome(image, result, t1 - t0, t2 - t1, backend, png)


async def _run(request: Request, state: ServiceState, params: DetectParams, draw: bool) -> tuple[Outcome, float]:
    start = time.perf_counter()
    data, params = await read_upload(request, params)
    backend = select_backend(params, state)
    options = search_options(params, state, force_trace=draw)
    job = partial(
        detect_job,
        state,
        backend,
        data,
        params.method,
        options,
        params.scale_factor,
        draw,
        bool(getattr(params, "reconstruction", False)),
    )
    with state.metrics.in_flight.track_inprogress():
        out = await state.runner.run(job)
    r = out.result
    state.metrics.observe_search(
        params.method, out.decode_s, out.search_s, r.n_fixations, len(r.faces),
        r.detector_pixels, out.image.width * out.image.height, detector=backend.name,
    )
    return out, start


def _server_timing(decode_ms: float, search_ms: float, total_ms: float) -> str:
    return f"decode;dur={decode_ms:.1f}, search;dur={search_ms:.1f}, total;dur={total_ms:.1f}"


# --------------------------------------------------------------------------- routes

ops_router = APIRouter(tags=["operations"])
v1_router = APIRouter(prefix="/v1", tags=["detection"], dependencies=[Depends(require_api_key)])


@ops_router.get("/healthz", response_model=Status, summary="Liveness")
async def healthz() -> Status:
    """Always 200 while the process serves HTTP."""
    return Status(status="ok")


@ops_router.get("/readyz", response_model=Status, responses=_errors(503), summary="Readiness")
async def readyz(request: Request) -> Status:
    """200 once every served detector's model is loaded and its start-up self-test
    detection passed. ``model``/``version`` are the default detector's."""
    state = get_state(request)
    served = state.backends.served
    return Status(
        status="ready",
        detail={
            "model": state.engine.model.name,
            "version": state.engine.model.version,
            "self_test_ms": round(sum(state.self_test_ms.values()), 1),
            "default_detector": state.backends.default,
            "detectors": {
                name: {
                    "model": b.model.name,
                    "version": b.model.version,
                    "self_test_ms": round(state.self_test_ms[name], 1),
                }
                for name, b in served.items()
            },
        },
    )


@ops_router.get(
    "/metrics",
    summary="Prometheus metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
)
async def metrics(request: Request) -> Response:
    """Counters and histograms in the Prometheus text exposition format."""
    body, ctype = request.app.state.metrics.render()
    return Response(content=body, media_type=ctype)


@v1_router.get("/info", response_model=Info, responses=_errors(401, 503), summary="What is served")
async def info(state: Annotated[ServiceState, Depends(get_state)]) -> Info:
    """Model, detector, grid, limits and versions; ``model``/``detector`` are the default
    detector's, ``detectors`` lists every served one."""
    m = state.engine.model
    s = state.settings
    fovea = getattr(m, "fovea", None)
    default = state.backends.default
    detectors = {
        name: ServedDetector(
            model=ModelRef(name=b.model.name, version=b.model.version, detector=name),
            detector=_describe(b.model.detector),
            default=name == default,
        )
        for name, b in state.backends.served.items()
    }
    return Info(
        model={
            "name": m.name,
            "version": m.version,
            "no_face_prior": m.no_face_prior,
            "fovea": fovea.to_dict() if hasattr(fovea, "to_dict") else {},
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
        methods=["mipomdp", "full"],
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
    responses=_errors(400, 401, 413, 415, 422, 503, 504),
    openapi_extra=_request_body(DetectParams),
    summary="Find faces",
)
async def detect(
    request: Request,
    response: Response,
    params: Annotated[DetectParams, Query()],
    state: Annotated[ServiceState, Depends(get_state)],
) -> DetectResponse:
    """Find faces in an uploaded image by foveated search (or the full scan).

    No face is not an error: 200 with ``faces: []``.
    """
    out, start = await _run(request, state, params, draw=False)
    decode_ms, search_ms = out.decode_s * 1000.0, out.search_s * 1000.0
    total_ms = (time.perf_counter() - start) * 1000.0
    img = out.image
    body = DetectResponse.from_engine(
        out.result,
        ImageInfo(width=img.width, height=img.height, format=img.format, frames=img.frames,
                  orientation=img.orientation),
        Timings(decode_ms=decode_ms, search_ms=search_ms, total_ms=total_ms),
        ModelRef(name=out.backend.model.name, version=out.backend.model.version,
                 detector=out.backend.name),
        decode_reduction=img.reduction,
    )
    response.headers["Server-Timing"] = _server_timing(decode_ms, search_ms, total_ms)
    return body


@v1_router.post(
    "/detect/visualize",
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}}, "description": "The search drawn as a PNG."},
        **_errors(400, 401, 413, 415, 422, 503, 504),
    },
    openapi_extra=_request_body(VisualizeParams),
    summary="Draw the search",
)
async def visualize(
    request: Request,
    params: Annotated[VisualizeParams, Query()],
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
            "Server-Timing": _server_timing(out.decode_s * 1000.0, out.search_s * 1000.0, total_ms),
            "X-Faces": str(len(out.result.faces)),
            "X-Detector": out.backend.name,
        },
    )
