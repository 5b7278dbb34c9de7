"""OpenAPI helpers of the routes: error responses and the two accepted request bodies."""

from __future__ import annotations

from typing import Any

from .schemas import DetectParams, ErrorResponse


def error_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    return {s: {"model": ErrorResponse} for s in statuses}


def request_body(params: type[DetectParams]) -> dict[str, Any]:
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
