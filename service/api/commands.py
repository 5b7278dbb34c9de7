"""``digital-eye serve``: run the HTTP API on uvicorn with the embedded default model.

Defaults come from :class:`~service.settings.Settings` (``DIGITAL_EYE_HOST``,
``DIGITAL_EYE_PORT``, ``DIGITAL_EYE_WORKERS``); flags override them. With one worker the
app is built in this process; with several, uvicorn starts each worker from the import
string ``service.api.app:app_from_env`` and every worker loads the model once and reads
its settings from the environment.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile

from ..settings import ENV_PREFIX, Settings

APP_FACTORY = "service.api.app:app_from_env"
"""Import string of the app factory uvicorn calls in each worker."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand.

    Parameters
    ----------
    subparsers : the ``add_subparsers()`` object of the main parser
    """
    defaults = Settings.model_fields
    p = subparsers.add_parser(
        "serve",
        help="serve the HTTP API (POST /v1/detect, /docs, /metrics)",
        description="Serve the HTTP API. Every option of the service is also an environment "
        f"variable {ENV_PREFIX}*; see docs/api.md.",
    )
    p.add_argument("--host", default=None,
                   help=f"bind address (default: {ENV_PREFIX}HOST or {defaults['host'].default})")
    p.add_argument("--port", type=int, default=None,
                   help=f"port (default: {ENV_PREFIX}PORT or {defaults['port'].default})")
    p.add_argument("--workers", type=int, default=None,
                   help=f"worker processes (default: {ENV_PREFIX}WORKERS or {defaults['workers'].default})")
    p.add_argument("--model", default=None,
                   help=f"model folder (default: {ENV_PREFIX}MODEL_DIR or the embedded model)")
    p.set_defaults(func=serve)


WORKER_HEALTHCHECK_S = 60
"""How long uvicorn's supervisor waits for a worker's health ping before killing it.
uvicorn's default (5 s) is shorter than a spawned worker's start-up (importing OpenCV,
FastAPI, loading the model) on a loaded 2-core machine, which made
``serve --workers 2`` kill and respawn its workers forever (found by the load tests)."""


def serve(args: argparse.Namespace) -> int:
    """Run uvicorn until interrupted; returns the exit code."""
    import uvicorn

    if args.model:
        os.environ[ENV_PREFIX + "MODEL_DIR"] = str(args.model)
    settings = Settings()
    host = args.host or settings.host
    port = settings.port if args.port is None else args.port
    workers = settings.workers if args.workers is None else args.workers
    if workers < 1:
        raise ValueError("--workers must be >= 1")
    _check_model(settings)
    common = dict(host=host, port=port, log_level=settings.log_level)
    if workers == 1:
        from .app import configure_logging, create_app

        configure_logging(settings.log_level)
        uvicorn.run(create_app(settings), **common)
        return 0

    # Several processes: share the CPU among them unless told otherwise, and aggregate
    # the Prometheus metrics of all workers (see service.api.metrics).
    if ENV_PREFIX + "THREADS" not in os.environ:
        os.environ[ENV_PREFIX + "THREADS"] = str(max(1, (os.cpu_count() or 1) // workers))
    made_dir = None
    if not os.environ.get("PROMETHEUS_MULTIPROC_DIR"):
        made_dir = tempfile.mkdtemp(prefix="digital-eye-metrics-")
        os.environ["PROMETHEUS_MULTIPROC_DIR"] = made_dir
    try:
        uvicorn.run(
            APP_FACTORY, factory=True, workers=workers,
            timeout_worker_healthcheck=WORKER_HEALTHCHECK_S, **common,
        )
    finally:
        if made_dir:
            shutil.rmtree(made_dir, ignore_errors=True)
    return 0


def _check_model(settings: Settings) -> None:
    """Fail with one clear line, before uvicorn starts, when a required detector backend
    (each one named in ``DIGITAL_EYE_DETECTORS``; haar under ``auto``) has no model."""
    from ..eye.model import default_model_dir
    from ..engine.served import MODEL_DIR_SETTING

    flags = {"haar": f"give --model or {ENV_PREFIX}MODEL_DIR", "cnn": f"give {ENV_PREFIX}CNN_MODEL_DIR"}
    for name in settings.requested_detectors() or ("haar",):
        folder = getattr(settings, MODEL_DIR_SETTING[name]) or default_model_dir(name)
        if not (folder / "model.json").is_file():
            raise FileNotFoundError(
                f"no model at {folder} (missing model.json) for the {name} detector; {flags[name]}"
            )
