"""``POST /v1/detect/batch``: several images in one request, each answered in order.

The images come as repeated multipart file fields ``image`` (each one's ``id`` is its file
name) or as JSON ``{"images": [{"image": "<base64>", "id": ...}, ...]}``; further form
fields, JSON keys and query parameters are options shared by all, validated as those of
``/v1/detect``. Each image then takes the single-image path
(:func:`~service.api.detect_routes.search_image`, on the search threads, never on the
event loop), at most ``threads`` of one batch at a time; one image's error becomes its own
item (its status and the error ``/v1/detect`` would have answered) and the others go on.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Annotated, Collection

from fastapi import APIRouter, Depends, Request
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..engine.decode import DecodeError
from ..engine.served import BackendUnavailable
from ..eye.detectors import ImageError
from . import json_body
from .dependencies import get_state, require_api_key
from .detect_routes import detect_response, search_image, search_options, select_backend
from .errors import ApiError, engine_error, payload_too_large
from .json_body import BatchImage
from .openapi import batch_request_body, error_responses, query_parameters
from .options import query_options
from .schemas import BatchItem, BatchResponse, DetectParams, ErrorDetail
from .state import ServiceState
from .upload import JSON, MAX_FORM_FIELDS, media_type, merge, off_loop, single_values

log = logging.getLogger("service.api")

BATCH_PATH = "/v1/detect/batch"
"""The route; its body limit is ``max_batch_bytes`` (see ``BodySizeLimitMiddleware``)."""


async def read_batch(request: Request, params: DetectParams, state: ServiceState) -> tuple[list[BatchImage], DetectParams]:
    """The images of a batch (each its bytes or its own error) and the shared options.

    Raises
    ------
    ApiError
        For the whole request: 415 (neither multipart nor JSON), 422 ``missing_image``,
        ``too_many_images``, ``validation_error``; 400 ``invalid_json``; 413 (streaming).
    """
    s = state.settings
    media = media_type(request)
    if media == JSON:
        body = await request.body()
        images, fields = await off_loop(request, json_body.parse_batch, body, s.max_batch_images, s.max_body_bytes)
        return images, (merge(params, fields, "body") if fields else params)
    if media != "multipart/form-data":
        raise ApiError(
            415, "unsupported_media_type",
            f"Content-Type {media or '(none)'!r} is not accepted here: send multipart/form-data "
            "with repeated file fields `image` (curl: -F image=@a.jpg -F image=@b.jpg), or JSON "
            "{\"images\": [{\"image\": \"<base64>\", \"id\": \"a\"}, ...]}",
        )
    try:
        form = await request.form(max_files=s.max_batch_images, max_fields=MAX_FORM_FIELDS)
    except StarletteHTTPException as e:
        if "Too many files" in str(e.detail):
            raise ApiError(
                422, "too_many_images",
                f"more than {s.max_batch_images} images in one batch (DIGITAL_EYE_MAX_BATCH_IMAGES)",
            ) from None
        raise
    try:
        files: list[UploadFile] = []
        pairs = []
        for name, value in form.multi_items():
            if isinstance(value, UploadFile):
                if name != "image":
                    raise ApiError(422, "validation_error", f"form field {name!r} must not be a file (images go in `image`)")
                files.append(value)
            elif name == "image":
                raise ApiError(422, "validation_error", "form field `image` must be a file")
            else:
                pairs.append((name, value))
        fields = single_values(pairs, "form")
        if not files:
            raise ApiError(422, "missing_image", "multipart body has no file field `image`")
        images = []
        for f in files:
            data = await f.read()
            too_big = len(data) > s.max_body_bytes
            images.append(BatchImage(f.filename or None, None if too_big else data,
                                     payload_too_large(s.max_body_bytes) if too_big else None))
    finally:
        await form.close()
    return images, (merge(params, fields) if fields else params)


def _failed(index: int, ident: str | None, err: ApiError) -> BatchItem:
    return BatchItem(
        index=index, id=ident, status=err.status,
        error=ErrorDetail(code=err.code, message=err.message, details=err.details),
    )


async def _one(
    state: ServiceState, params: DetectParams, query: Collection[str], index: int,
    image: BatchImage, slots: asyncio.Semaphore, start: float,
) -> BatchItem:
    """One image of the batch through the single-image path; its error is its own item."""
    if image.error is not None or image.data is None:
        return _failed(index, image.id, image.error or ApiError(422, "missing_image", "no image"))
    async with slots:
        try:
            out = await search_image(state, image.data, params, query=query)
        except ApiError as e:
            return _failed(index, image.id, e)
        except (DecodeError, ImageError, BackendUnavailable) as e:
            return _failed(index, image.id, engine_error(e))
        except Exception:  # noqa: BLE001 - a bug on one image must not fail the others
            log.exception("unhandled error on image %d of a batch", index)
            return _failed(index, image.id, ApiError(500, "internal_error", "internal server error (logged on the server)"))
    return BatchItem(index=index, id=image.id, status=200, result=detect_response(out, start, state))


batch_router = APIRouter(prefix="/v1", tags=["detection"], dependencies=[Depends(require_api_key)])


@batch_router.post(
    "/detect/batch",
    response_model=BatchResponse,
    responses=error_responses(400, 401, 413, 415, 422, 503),
    openapi_extra={**batch_request_body(DetectParams), **query_parameters(DetectParams)},
    summary="Find faces in several images",
)
async def detect_batch(
    request: Request,
    params: Annotated[DetectParams, Depends(query_options(DetectParams))],
    state: Annotated[ServiceState, Depends(get_state)],
) -> BatchResponse:
    """Find faces in each of several images (at most `DIGITAL_EYE_MAX_BATCH_IMAGES`, a body
    of at most `DIGITAL_EYE_MAX_BATCH_BYTES`), with options shared by all.

    200 with one item per image, in request order: `status` 200 and its `result` (the
    answer of `/v1/detect`), or the status and `error` `/v1/detect` would have answered for
    that image alone. Options that are wrong for all images fail the whole request (422).
    """
    start = time.perf_counter()
    images, params = await read_batch(request, params, state)
    query = request.query_params
    select_backend(params, state, query)  # options wrong for every image: one 422 for the request
    search_options(params, state, query=query)
    slots = asyncio.Semaphore(state.settings.threads)
    items = await asyncio.gather(*(_one(state, params, query, i, im, slots, start) for i, im in enumerate(images)))
    return BatchResponse(results=list(items), failed=sum(it.status != 200 for it in items))
