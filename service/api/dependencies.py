"""The routes' dependencies: the worker's state and the API key check."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Request, Security
from fastapi.security import APIKeyHeader

from .errors import ApiError
from .state import ServiceState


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
