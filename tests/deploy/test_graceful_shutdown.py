"""The graceful life cycle of `digital-eye serve` (issue 13, item 3), on a real process.

On SIGTERM: `/readyz` turns 503 `draining` first while the server still answers
(`--drain-delay`), then the listener closes, the requests in flight finish within
`--graceful-timeout`, and the process exits. The slow requests are full scans of a
1000 x 1000 noise image (seconds each, with one search thread); `/metrics`' in-flight gauge
says when they are running. The waits below are hang guards, not speed checks.
"""

from __future__ import annotations

import io
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from PIL import Image

from tests.serving import free_port, model_dir, wait_ready

REPO = Path(__file__).resolve().parents[2]
GUARD_S = 240.0
"""Longest wait for anything here (a hang guard on a loaded 2-core machine)."""


@pytest.fixture(scope="module")
def slow_png() -> bytes:
    noise = (np.random.default_rng(13).random((1000, 1000)) * 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(noise).save(buf, "PNG")
    return buf.getvalue()


@pytest.fixture(scope="module")
def small_png() -> bytes:
    gray = (np.random.default_rng(1).random((120, 160)) * 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(gray).save(buf, "PNG")
    return buf.getvalue()


def _start(tmp: Path, *flags: str) -> tuple[subprocess.Popen, str, Path]:
    port = free_port()
    env = {**os.environ, "DIGITAL_EYE_THREADS": "1", "DIGITAL_EYE_REQUEST_TIMEOUT_S": "600",
           "DIGITAL_EYE_LOG_LEVEL": "info"}
    for var in ("DIGITAL_EYE_API_KEY", "PROMETHEUS_MULTIPROC_DIR", "DIGITAL_EYE_WORKERS"):
        env.pop(var, None)
    log = tmp / f"server-{port}.log"
    cmd = [sys.executable, "-m", "service", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--workers", "1", "--model", str(model_dir(tmp)), *flags]
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=REPO)
    base = f"http://127.0.0.1:{port}"
    wait_ready(base, proc, log, GUARD_S)
    return proc, base, log


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def _post_in_background(base: str, body: bytes, n: int) -> tuple[list[threading.Thread], list]:
    """``n`` slow full scans, each on its own connection; their outcomes land in the list."""
    outcomes: list = []

    def one() -> None:
        try:
            r = httpx.post(base + "/v1/detect?method=full&trace=false", content=body,
                           headers={"content-type": "image/png"}, timeout=GUARD_S)
            outcomes.append(r.status_code)
        except httpx.HTTPError as exc:
            outcomes.append(type(exc).__name__)

    threads = [threading.Thread(target=one, daemon=True) for _ in range(n)]
    for t in threads:
        t.start()
    return threads, outcomes


def _wait_in_flight(base: str, proc: subprocess.Popen, at_least: int) -> None:
    deadline = time.monotonic() + GUARD_S
    while time.monotonic() < deadline and proc.poll() is None:
        text = httpx.get(base + "/metrics", timeout=10).text
        m = re.search(r"^digital_eye_searches_in_flight(?:\{[^}]*\})? ([0-9.e+]+)$", text, re.M)
        if m and float(m.group(1)) >= at_least:
            return
        time.sleep(0.05)
    pytest.fail("the slow requests never showed up as in flight")


def test_sigterm_turns_readiness_off_first_then_finishes_in_flight_and_exits(tmp_path, slow_png, small_png):
    proc, base, log = _start(tmp_path, "--drain-delay", "3", "--graceful-timeout", "120")
    try:
        threads, outcomes = _post_in_background(base, slow_png, 2)
        _wait_in_flight(base, proc, 2)
        proc.send_signal(signal.SIGTERM)
        # readiness first: 503 draining at once, while the process still answers
        r = httpx.get(base + "/readyz", timeout=10, headers={"connection": "close"})
        assert r.status_code == 503 and r.json()["error"]["code"] == "draining"
        assert httpx.get(base + "/healthz", timeout=10).status_code == 200
        d = httpx.post(base + "/v1/detect", content=small_png, headers={"content-type": "image/png"},
                       timeout=GUARD_S)
        assert d.status_code == 200, d.text  # a request arriving while draining is still answered
        proc.wait(timeout=GUARD_S)
        for t in threads:
            t.join(timeout=GUARD_S)
        assert outcomes == [200, 200], outcomes  # the requests in flight finished
        assert proc.returncode in (0, -signal.SIGTERM), log.read_text()
        text = log.read_text()
        assert "readiness off" in text and "Traceback" not in text, text
        with pytest.raises(httpx.ConnectError):  # and nothing listens any more
            httpx.get(base + "/healthz", timeout=5)
    finally:
        _stop(proc)


def test_requests_in_flight_are_bounded_by_the_graceful_timeout(tmp_path, slow_png):
    proc, base, log = _start(tmp_path, "--graceful-timeout", "1")
    try:
        threads, outcomes = _post_in_background(base, slow_png, 6)  # ~6 searches queued on 1 thread
        _wait_in_flight(base, proc, 6)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=GUARD_S)
        waited = time.monotonic() - t0
        for t in threads:
            t.join(timeout=GUARD_S)
        # the bound, not a speed check: the queued work alone is several times longer
        # than the 1 s bound plus the one search that was running when it passed
        assert len(outcomes) == 6 and outcomes.count(200) < 6, outcomes
        assert "timeout graceful shutdown exceeded" in log.read_text()
        assert proc.returncode in (0, -signal.SIGTERM), log.read_text()
        assert waited < GUARD_S
    finally:
        _stop(proc)


def test_drain_and_graceful_flags_are_checked():
    from service.cli import main

    assert main(["serve", "--graceful-timeout", "-1"]) == 2
