"""The app factory: :func:`create_app` wires settings, engine, executor, metrics and errors.

Everything a request needs lives on ``app.state`` (``settings``, ``metrics``, and, once
the lifespan has loaded the models and passed the self-tests, ``service``, a
:class:`~service.api.state.ServiceState`); routes receive it through dependencies. Each served detector backend's model is loaded once per worker
process, at start-up.
"""

from __future__ import annotations

import asyncio
import logging
import os
import signal
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from typing import Any, AsyncIterator, Callable, Mapping

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.middleware.cors import CORSMiddleware
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import ClientDisconnect

from .. import __version__
from ..engine.backend import Backend
from ..engine.decode import DecodeError, ImageLimits
from ..engine.native_threads import limit_native_threads
from ..engine.served import BackendUnavailable, load_backends, self_test
from ..eye.detectors import ImageError
from ..settings import Settings
from .batch_routes import BATCH_PATH, batch_router
from .dependencies import ApiKeys
from .demo_routes import demo_router
from .detect_routes import v1_router
from .docs_routes import docs_router
from .errors import ApiError, BodyTooLarge, body_timeout, engine_error
from .logs import configure_logging
from .memory import set_mmap_threshold
from .readiness import WorkerReadiness
from .metrics import Metrics, MetricsMiddleware
from .middleware import REQUEST_ID_HEADER, RequestContextMiddleware, request_context
from .ops_routes import ops_router
from .track_routes import track_router
from .runner import SearchRunner, within
from .state import ServiceState

log = logging.getLogger("service.api")

class BodySizeLimitMiddleware:
    """Refuse request bodies over ``max_bytes`` while they stream in (413).

    A declared ``Content-Length`` over the limit is refused the first time the app asks
    for the body, before a byte of it is read (so no ``100 Continue`` is sent); otherwise
    the bytes are counted as they arrive and the upload is cut off as soon as the count
    passes the limit. A client that sends nothing for ``idle_timeout_s`` gets 408. The
    errors are raised inside the route, so they are answered by the JSON error handler
    and counted by the metrics under their route. Reading happens on the event loop
    without a thread, so slow uploads never hold up other requests.

    Parameters
    ----------
    app : ASGI app
    max_bytes : int
    idle_timeout_s : float, optional
    path_limits : mapping of str to int, optional
        Other limits for some paths (``/v1/detect/batch``: ``max_batch_bytes``).
    """

    def __init__(
        self,
        app: Any,
        max_bytes: int,
        idle_timeout_s: float | None = None,
        path_limits: Mapping[str, int] | None = None,
    ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.idle_timeout_s = idle_timeout_s
        self.path_limits = dict(path_limits or {})

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = None
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = None
        limit = self.path_limits.get(scope.get("path", ""), self.max_bytes)
        timeout = self.idle_timeout_s
        received = 0

        async def limited_receive() -> dict:
            nonlocal received
            if declared is not None and declared > limit:
                raise BodyTooLarge(limit)
            try:
                message = await within(receive(), timeout)
            except asyncio.TimeoutError:
                raise body_timeout(timeout) from None
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        await self.app(scope, limited_receive, send)


def _error(
    request: Request, status: int, code: str, message: str,
    headers: dict | None = None, details: list | None = None,
) -> JSONResponse:
    body: dict[str, Any] = {"code": code, "message": message}
    if details is not None:
        body["details"] = details
    ctx = request_context(request.scope)
    if ctx is not None:
        body["request_id"] = ctx.request_id
    return JSONResponse({"error": body}, status_code=status, headers=headers)


_HTTP_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    413: "payload_too_large",
    415: "unsupported_media_type",
}


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> JSONResponse:
        return _error(request, exc.status, exc.code, exc.message, exc.headers or None, exc.details)

    @app.exception_handler(DecodeError)
    @app.exception_handler(ImageError)
    @app.exception_handler(BackendUnavailable)
    async def _engine_error(request: Request, exc: Exception) -> JSONResponse:
        api = engine_error(exc)
        return _error(request, api.status, api.code, api.message)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _HTTP_CODES.get(exc.status_code, f"http_{exc.status_code}")
        message = exc.detail if isinstance(exc.detail, str) else code.replace("_", " ")
        return _error(request, exc.status_code, code, message, getattr(exc, "headers", None))

    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
        details = [
            {"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
            for e in exc.errors()
        ]
        message = "; ".join(f"{'.'.join(d['loc'])}: {d['msg']}" for d in details) or "invalid request"
        return _error(request, 422, "validation_error", message, details=details)

    @app.exception_handler(ClientDisconnect)
    async def _disconnect(request: Request, exc: ClientDisconnect) -> JSONResponse:
        log.info("client disconnected during the upload: %s %s", request.method, request.url.path)
        return _error(request, 400, "client_disconnected", "the client went away during the upload")

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        # answered by Starlette's outermost middleware, past the request-id middleware:
        # the header is set here
        ctx = request_context(request.scope)
        headers = {REQUEST_ID_HEADER: ctx.request_id} if ctx is not None else None
        return _error(request, 500, "internal_error", "internal server error (logged on the server)", headers)


def create_app(
    settings: Settings | None = None, backends: Backend | Mapping[str, Backend] | None = None
) -> FastAPI:
    """Build the FastAPI app.

    Parameters
    ----------
    settings : Settings, optional
        Default: read from the environment.
    backends : Backend or dict of Backend, optional
        Default: each served backend's model loaded from its folder at start-up
        (:func:`~service.engine.served.load_backends`). Tests give one backend (served as
        the detector its model names) or ``{detector name: Backend}``.

    Returns
    -------
    FastAPI
        Serve it with uvicorn; the model is loaded and self-tested in its lifespan.
    """
    settings = settings or Settings()
    metrics = Metrics()
    given = {backends.name: backends} if isinstance(backends, Backend) else backends

    app = FastAPI(
        title="digital-eye",
        version=__version__,
        description="Finds faces by foveated infomax search (Butko & Movellan, "
        "\"Infomax Control of Eye Movements\"). Errors are always "
        "`{\"error\": {\"code\", \"message\"}}`; see docs/api.md.",
        lifespan=_lifespan(settings, metrics, given),
        docs_url=None,  # /docs and /redoc with their assets served here: docs_routes
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.metrics = metrics
    app.state.ready = False
    app.state.readiness = WorkerReadiness(settings.ready_dir, settings.workers, os.getpid())
    app.state.draining = False
    app.state.api_keys = ApiKeys(settings.api_key_list())
    _install_error_handlers(app)
    app.include_router(ops_router)
    app.include_router(v1_router)
    app.include_router(track_router)
    app.include_router(batch_router)
    app.include_router(docs_router)
    app.include_router(demo_router)
    if not app.state.api_keys:
        _make_api_key_optional_in_schema(app)
    app.add_middleware(
        BodySizeLimitMiddleware,
        max_bytes=settings.max_body_bytes,
        idle_timeout_s=settings.body_timeout_s,
        path_limits={BATCH_PATH: settings.max_batch_bytes},
    )
    app.add_middleware(MetricsMiddleware, metrics=metrics)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST"],
            allow_headers=["Content-Type", "X-API-Key", REQUEST_ID_HEADER],
            expose_headers=["Server-Timing", REQUEST_ID_HEADER, "X-Faces", "X-Detector"],
            max_age=600,
        )
    app.add_middleware(RequestContextMiddleware)  # outermost: every response has an id
    return app


DRAIN_SIGNALS = (signal.SIGTERM, signal.SIGINT)
"""The signals on which a worker stops: the server's own handler (uvicorn's) runs after ours."""


def _readiness_off_on_signal(app: FastAPI) -> Callable[[], None]:
    """Turn readiness off the moment a stop signal arrives, then pass it on.

    The graceful life cycle (``digital-eye serve``, docs/deploy.md): on SIGTERM ``/readyz``
    answers 503 ``draining`` at once, so load balancers and Kubernetes take the replica out
    of rotation; the server meanwhile goes on answering (``--drain-delay``), then stops
    accepting connections and finishes the requests in flight within ``--graceful-timeout``
    (uvicorn's shutdown), then the lifespan ends. Our handler runs in front of whatever was
    installed (uvicorn's), which it then calls. Signals can only be caught in the main
    thread; elsewhere (the test client's portal thread) this does nothing.

    Returns
    -------
    callable
        Puts the previous handlers back (at the end of the lifespan).
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous: dict[int, Any] = {}

    def handler(sig: int, frame: Any) -> None:
        if not app.state.draining:
            app.state.draining = True
            log.info("%s: readiness off (/readyz 503), draining", signal.Signals(sig).name)
        prev = previous.get(sig)
        if callable(prev):
            prev(sig, frame)
        elif prev == signal.SIG_DFL:
            signal.signal(sig, signal.SIG_DFL)
            signal.raise_signal(sig)

    for sig in DRAIN_SIGNALS:
        previous[sig] = signal.getsignal(sig)
        signal.signal(sig, handler)

    def restore() -> None:
        for sig, prev in previous.items():
            if signal.getsignal(sig) is handler:
                signal.signal(sig, prev if prev is not None else signal.SIG_DFL)

    return restore


def _lifespan(
    settings: Settings, metrics: Metrics, given: Mapping[str, Backend] | None
) -> Callable[[FastAPI], Any]:
    """The app's lifespan: load and self-test every served backend on the search threads,
    publish the :class:`ServiceState`, turn readiness on (and off again on a stop signal
    or at shutdown)."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.ready = False
        set_mmap_threshold(settings.malloc_mmap_threshold)
        limit_native_threads(settings.native_threads)  # before the CNN's libgomp loads
        executor = ThreadPoolExecutor(max_workers=settings.threads, thread_name_prefix="eye-search")
        try:
            loop = asyncio.get_running_loop()
            served = await loop.run_in_executor(executor, load_backends, settings, given)
            runner = SearchRunner(executor, settings.max_pending, settings.request_timeout_s)
            self_test_ms = {}
            for name, b in served.served.items():
                self_test_ms[name] = await loop.run_in_executor(executor, self_test, b)
                metrics.model_info.labels(b.model.name, b.model.answers_version).set(1)
            app.state.service = ServiceState(
                settings=settings,
                backends=served,
                runner=runner,
                metrics=metrics,
                limits=ImageLimits.from_settings(settings),
                self_test_ms=self_test_ms,
            )
            app.state.ready = True
            app.state.readiness.mark_ready()
            restore_signals = _readiness_off_on_signal(app)
            for name, b in served.served.items():
                log.info(
                    "detector %s%s: model %s %s loaded, self-test %.0f ms",
                    name, " (default)" if name == served.default else "",
                    b.model.name, b.model.answers_version, self_test_ms[name],
                )
            for name, reason in served.unavailable.items():
                log.info("detector %s not served: %s", name, reason)
            log.info("default detector %s, %d search threads", served.default, settings.threads)
            try:
                yield
            finally:
                restore_signals()
        finally:
            app.state.ready = False
            app.state.readiness.clear()
            executor.shutdown(wait=True, cancel_futures=True)

    return lifespan


def _make_api_key_optional_in_schema(app: FastAPI) -> None:
    """Without a configured key, say so in the OpenAPI schema: an empty security
    requirement (``{}``) beside the key means "or none"."""
    build = app.openapi

    def openapi() -> dict:
        if app.openapi_schema is None:
            schema = build()
            for path in schema.get("paths", {}).values():
                for op in path.values():
                    if isinstance(op, dict) and op.get("security") and {} not in op["security"]:
                        op["security"] = [{}, *op["security"]]
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def app_from_env() -> FastAPI:
    """Factory for ``uvicorn --factory service.api.app:app_from_env``: settings from the
    environment, logging at their level (each uvicorn worker calls this once)."""
    settings = Settings()
    configure_logging(settings.log_level, settings.log_format)
    return create_app(settings)
