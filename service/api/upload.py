"""Reading an upload: the image bytes and the options from the query and the form.

An image comes as a multipart field ``image`` (options may be further form fields, which
override query parameters of the same name) or as the raw body with an ``image/*`` or
``application/octet-stream`` Content-Type.
"""

from __future__ import annotations

from typing import Any, TypeVar

from fastapi import Request
from pydantic import ValidationError
from starlette.datastructures import UploadFile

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
