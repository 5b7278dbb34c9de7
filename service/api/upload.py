"""Reading an upload: the image bytes and the options from the query and the form.

An image comes as a multipart field ``image`` (options may be further form fields, which
override query parameters of the same name), as the raw body with an ``image/*`` or
``application/octet-stream`` Content-Type, or as JSON ``{"image": "<base64>", ...options}``
(:mod:`service.api.json_body`; parsed on the search threads, not on the event loop).
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, TypeVar

from fastapi import Request
from pydantic import ValidationError
from starlette.datastructures import UploadFile

from . import json_body
from .errors import ApiError
from .schemas import DetectParams

P = TypeVar("P", bound=DetectParams)

RAW_TYPES = ("application/octet-stream",)
"""Accepted besides ``image/*`` for a raw body."""
MAX_FORM_FIELDS = 32
"""Form fields a multipart body may carry besides the image (more answer 400)."""


async def read_upload(request: Request, params: P) -> tuple[bytes, P]:
    """The image bytes and the options merged from the query and the form.

    Raises
    ------
    ApiError
        415 for a Content-Type that is neither multipart, ``image/*``, octet-stream nor
        JSON; 422 ``missing_image`` / ``validation_error`` / ``invalid_base64``; 400
        ``invalid_json``; 413 (raised while streaming).
    """
    media = media_type(request)
    if media == JSON:
        body = await request.body()
        limit = request.app.state.settings.max_body_bytes
        data, fields = await off_loop(request, json_body.parse_single, body, limit)
        return data, (merge(params, fields, "body") if fields else params)
    if media == "multipart/form-data":
        form = await request.form(max_files=1, max_fields=MAX_FORM_FIELDS)
        try:
            image = form.get("image")
            if not isinstance(image, UploadFile):
                raise ApiError(422, "missing_image", "multipart body has no file field `image`")
            pairs = []
            for name, value in form.multi_items():
                if name == "image":
                    continue
                if isinstance(value, UploadFile):
                    raise ApiError(422, "validation_error", f"form field {name!r} must not be a file")
                pairs.append((name, value))
            fields = single_values(pairs, "form")
            data = await image.read()
        finally:
            await form.close()
        if fields:
            params = merge(params, fields)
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
        "file field `image`, the raw file with Content-Type image/*, or JSON "
        "{\"image\": \"<base64>\"} with Content-Type application/json "
        "(curl: -F image=@face.jpg, or --data-binary @face.jpg -H 'Content-Type: image/jpeg')",
    )


JSON = "application/json"


def media_type(request: Request) -> str:
    """The request's media type, lower case, without parameters (``""`` for none)."""
    return request.headers.get("content-type", "").split(";", 1)[0].strip().lower()


async def off_loop(request: Request, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` on the worker's search threads (bounded like a search: 503 ``busy``
    when full), or inline before start-up finished (the routes refuse that state anyway)."""
    state = getattr(request.app.state, "service", None)
    if state is None:
        return fn(*args)
    return await state.runner.run(fn, *args)


def single_values(pairs: Iterable[tuple[str, Any]], where: str) -> dict[str, Any]:
    """``{name: value}`` of the query's or the form's ``pairs``: a name repeated with the
    same value counts once; with different values it is refused (422 ``validation_error``,
    ``loc`` ``[where, name]``), since one of them would be dropped without a word."""
    out: dict[str, Any] = {}
    for name, value in pairs:
        if name in out and out[name] != value:
            message = f"given more than once, with different values ({out[name]!r}, {value!r})"
            raise ApiError(422, "validation_error", f"{where}.{name}: {message}",
                           details=[{"loc": [where, name], "msg": message, "type": "value_error"}])
        out[name] = value
    return out


def merge(params: P, fields: dict[str, Any], where: str = "form") -> P:
    """``params`` overridden by ``fields`` (form fields or JSON keys: the documented
    precedence), validated by the same rules (422 ``validation_error``, its ``loc``
    starting with ``where``)."""
    merged = {**params.model_dump(exclude_unset=True), **fields}
    try:
        return type(params).model_validate(merged)
    except ValidationError as e:
        details = [
            {"loc": [where, *map(str, err["loc"])], "msg": err["msg"], "type": err["type"]}
            for err in e.errors()
        ]
        message = "; ".join(f"{'.'.join(d['loc'])}: {d['msg']}" for d in details)
        raise ApiError(422, "validation_error", message, details=details) from None
