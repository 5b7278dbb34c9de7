"""Server-level robustness fixtures: a real uvicorn process with 2 workers on a free
loopback port, and a check that it is still healthy.

The server is started the way ``digital-eye serve --workers 2`` starts it (the factory
``service.api.app:app_from_env`` in every worker, one search thread each, a fresh
Prometheus multiprocess directory), but by uvicorn's own command line so that the worker
health-check timeout can be raised from uvicorn's 5 s: on a CPU-starved shared machine a
spawned worker needs longer than that to import the app, and uvicorn's supervisor then
kills and respawns it forever (see ``service/api/commands.py``, ``WORKER_HEALTHCHECK_S``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import httpx
import pytest

from service.api.commands import WORKER_HEALTHCHECK_S
from service.api.workers import worker_pids
from tests.serving import free_port as _free_port, model_dir as _model_dir, server_process, wait_ready

REPO = Path(__file__).resolve().parents[2]
START_WAIT_S = 180.0
"""Longest wait for both workers to become ready (a guard against hanging, not a check)."""
WORKERS = 2
BODY_LIMIT = 2_000_000
"""``DIGITAL_EYE_MAX_BODY_BYTES`` of the test server (small, so oversized uploads are quick)."""
BODY_TIMEOUT_S = 120
"""``DIGITAL_EYE_BODY_TIMEOUT_S``: long, so stalled uploads stay stalled during a test."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip this folder's ``slow`` tests unless the run selects them (``-m slow``) or
    ``DIGITAL_EYE_SLOW=1``: the plain ``pytest -q`` stays fast."""
    if "slow" in (config.getoption("-m") or "") or os.environ.get("DIGITAL_EYE_SLOW") == "1":
        return
    here = Path(__file__).resolve().parent
    skip = pytest.mark.skip(reason="slow: run with -m slow (or DIGITAL_EYE_SLOW=1)")
    for item in items:
        if "slow" in item.keywords and here in Path(str(item.fspath)).resolve().parents:
            item.add_marker(skip)


@dataclass
class LiveServer:
    """A running server: its URL, process, first worker PIDs and log."""

    base: str
    port: int
    proc: subprocess.Popen
    pids: list[int]
    log: Path

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[LiveServer]:
    """``uvicorn --factory service.api.app:app_from_env --workers 2`` on 127.0.0.1."""
    tmp = tmp_path_factory.mktemp("robustness")
    port = _free_port()
    metrics_dir = tempfile.mkdtemp(prefix="digital-eye-metrics-")
    env = {
        **os.environ,
        "DIGITAL_EYE_MODEL_DIR": str(_model_dir(tmp)),
        "DIGITAL_EYE_THREADS": "1",
        "DIGITAL_EYE_MAX_BODY_BYTES": str(BODY_LIMIT),
        "DIGITAL_EYE_BODY_TIMEOUT_S": str(BODY_TIMEOUT_S),
        "DIGITAL_EYE_LOG_LEVEL": "warning",
        "PROMETHEUS_MULTIPROC_DIR": metrics_dir,
    }
    env.pop("DIGITAL_EYE_API_KEY", None)
    env.pop("DIGITAL_EYE_IMAGE_FORMATS", None)
    log = tmp / "server.log"
    cmd = [sys.executable, "-m", "uvicorn", "--factory", "service.api.app:app_from_env",
           "--host", "127.0.0.1", "--port", str(port), "--workers", str(WORKERS),
           "--timeout-worker-healthcheck", str(WORKER_HEALTHCHECK_S), "--log-level", "warning"]
    base = f"http://127.0.0.1:{port}"
    try:
        with server_process(cmd, env, log, REPO) as proc:
            # several readies in a row: each worker should have answered at least once
            wait_ready(base, proc, log, START_WAIT_S, in_a_row=4 * WORKERS)
            pids = worker_pids(proc.pid)
            assert len(pids) == WORKERS, pids
            yield LiveServer(base=base, port=port, proc=proc, pids=pids, log=log)
    finally:
        shutil.rmtree(metrics_dir, ignore_errors=True)


@pytest.fixture(scope="session")
def small_jpeg() -> bytes:
    """A 96 x 72 JPEG (a GENKI face shrunk when the dataset is there, else generated)."""
    from .corpus import photo, encode

    return encode(photo().resize((96, 72)), "JPEG", quality=90)


def assert_healthy(server: LiveServer, jpeg: bytes) -> None:
    """The server still serves: ``/healthz`` and ``/readyz`` answer 200 and a good image
    is searched (on fresh connections, so both workers are likely asked), and neither
    worker died or was replaced since start-up."""
    with httpx.Client(base_url=server.base, timeout=120, headers={"connection": "close"}) as c:
        for _ in range(WORKERS):
            assert c.get("/healthz").status_code == 200
            assert c.get("/readyz").status_code == 200
        r = c.post("/v1/detect", content=jpeg, params={"max_fixations": 2},
                   headers={"content-type": "image/jpeg"})
        assert r.status_code == 200, r.text
    assert server.proc.poll() is None, server.log_text()
    assert worker_pids(server.proc.pid) == server.pids, f"a worker was replaced:\n{server.log_text()}"
