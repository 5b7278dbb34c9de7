"""Operations routes: liveness, readiness and Prometheus metrics (no API key needed)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from .dependencies import get_state
from .errors import ApiError
from .openapi import error_responses
from .schemas import Status


ops_router = APIRouter(tags=["operations"])


@ops_router.get("/healthz", response_model=Status, summary="Liveness")
async def healthz() -> Status:
    """Always 200 while the process serves HTTP."""
    return Status(status="ok")


@ops_router.get("/readyz", response_model=Status, responses=error_responses(503), summary="Readiness")
async def readyz(request: Request) -> Status:
    """200 once every served detector's model is loaded and its start-up self-test
    detection passed -- in every worker of the server (:mod:`service.api.readiness`: 503
    ``not_ready`` while one still loads); 503 ``draining`` from the moment the process got
    SIGTERM (it still answers the requests that reach it until it stops).
    ``model``/``version`` are the default detector's."""
    if getattr(request.app.state, "draining", False):
        raise ApiError(503, "draining", "shutting down: finishing the requests in flight")
    state = await get_state(request)
    every, ready = request.app.state.readiness.all_ready()
    if not every:
        expected = request.app.state.readiness.expected
        raise ApiError(503, "not_ready", f"{ready} of {expected} workers ready (the others are still loading)",
                       headers={"Retry-After": "1"})
    served = state.backends.served
    return Status(
        status="ready",
        detail={
            "model": state.default.model.name,
            "version": state.default.model.answers_version,
            "self_test_ms": round(sum(state.self_test_ms.values()), 1),
            "default_detector": state.backends.default,
            "workers_ready": ready,
            "detectors": {
                name: {
                    "model": b.model.name,
                    "version": b.model.answers_version,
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


