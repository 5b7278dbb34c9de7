"""End to end: `python -m service serve` as a real uvicorn process on a free local port,
spoken to over real HTTP (httpx and raw sockets)."""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path
from typing import Iterator

import httpx
import pytest

from service.api.schemas import DetectResponse

from tests.serving import free_port as _free_port, model_dir as _model_dir, sequential_and_concurrent, server_process, wait_ready

START_WAIT_S = 300.0
"""Longest wait for the server to become ready (a guard against hanging, not a check)."""
BODY_LIMIT = 2_000_000


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Iterator[str]:
    tmp = tmp_path_factory.mktemp("e2e")
    port = _free_port()
    env = {
        **os.environ,
        "DIGITAL_EYE_MAX_BODY_BYTES": str(BODY_LIMIT),
        "DIGITAL_EYE_THREADS": "2",
        "DIGITAL_EYE_REQUEST_TIMEOUT_S": "600",
        "DIGITAL_EYE_LOG_LEVEL": "warning",
    }
    env.pop("DIGITAL_EYE_API_KEY", None)
    env.pop("PROMETHEUS_MULTIPROC_DIR", None)
    log = tmp / "server.log"
    cmd = [sys.executable, "-m", "service", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--workers", "1", "--model", str(_model_dir(tmp))]
    base = f"http://127.0.0.1:{port}"
    with server_process(cmd, env, log, Path(__file__).resolve().parents[2]) as proc:
        wait_ready(base, proc, log, START_WAIT_S)
        yield base


def _port(base: str) -> int:
    return int(base.rsplit(":", 1)[1])


def _read_status(sock: socket.socket) -> tuple[int, bytes]:
    """Read until the end of the response headers (+ what came with them)."""
    data = b""
    while b"\r\n\r\n" not in data:
        try:
            chunk = sock.recv(65536)
        except ConnectionResetError:  # the server closed on unread upload bytes
            break
        if not chunk:
            break
        data += chunk
    status = int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/1.1 ") else -1
    return status, data


def test_multipart_upload_of_a_real_jpeg(server, grace_hopper_jpeg):
    r = httpx.post(server + "/v1/detect", files={"image": ("grace_hopper.jpg", grace_hopper_jpeg, "image/jpeg")},
                   params={"max_faces": 1}, timeout=600)
    assert r.status_code == 200, r.text
    body = DetectResponse.model_validate(r.json())
    assert (body.image.width, body.image.height) == (512, 600)
    assert body.method == "mipomdp" and body.n_fixations >= 1
    assert "search;dur=" in r.headers["server-timing"]


def test_visualize_over_http(server, astronaut_jpeg):
    r = httpx.post(server + "/v1/detect/visualize", content=astronaut_jpeg,
                   headers={"content-type": "image/jpeg"}, timeout=600)
    assert r.status_code == 200 and r.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_ops_endpoints_over_http(server):
    assert httpx.get(server + "/healthz").json()["status"] == "ok"
    assert "digital_eye_http_requests_total" in httpx.get(server + "/metrics").text
    assert httpx.get(server + "/openapi.json").json()["info"]["title"] == "digital-eye"
    assert httpx.get(server + "/v1/info").json()["limits"]["max_body_bytes"] == BODY_LIMIT


def test_declared_oversized_body_is_refused_before_it_is_sent(server):
    with socket.create_connection(("127.0.0.1", _port(server)), timeout=300) as s:
        s.sendall(b"POST /v1/detect HTTP/1.1\r\nHost: x\r\nContent-Type: image/jpeg\r\n"
                  b"Content-Length: 100000000\r\n\r\n")  # headers only, not one body byte
        status, data = _read_status(s)
    assert status == 413, data


def test_chunked_upload_is_cut_off_at_the_limit(server):
    with socket.create_connection(("127.0.0.1", _port(server)), timeout=300) as s:
        s.sendall(b"POST /v1/detect HTTP/1.1\r\nHost: x\r\nContent-Type: image/png\r\n"
                  b"Transfer-Encoding: chunked\r\n\r\n")
        chunk = b"\0" * 65536
        sent = 0
        try:
            while sent <= BODY_LIMIT + len(chunk):
                s.sendall(b"%x\r\n%s\r\n" % (len(chunk), chunk))
                sent += len(chunk)
        except (BrokenPipeError, ConnectionResetError):
            pass
        # The body is never terminated (no 0-length chunk): an answer means the server
        # stopped reading at the limit instead of waiting for the end.
        status, data = _read_status(s)
    assert status == 413, data


def test_a_stalled_upload_does_not_block_other_requests(server, astronaut_jpeg):
    with socket.create_connection(("127.0.0.1", _port(server)), timeout=300) as slow:
        slow.sendall(b"POST /v1/detect HTTP/1.1\r\nHost: x\r\nContent-Type: image/jpeg\r\n"
                     b"Content-Length: 100000\r\n\r\n" + astronaut_jpeg[:100])
        for _ in range(3):  # meanwhile, others are served
            r = httpx.post(server + "/v1/detect", content=astronaut_jpeg,
                           headers={"content-type": "image/jpeg"}, timeout=600)
            assert r.status_code == 200


def test_32_concurrent_http_requests_match_sequential(server, astronaut):
    from .helpers import encode

    small = astronaut.resize((128, 128))  # the property does not depend on size: keep it quick
    images = [encode(small.rotate(a), "JPEG") for a in (0, 90, 180, 270)]
    jobs = [(img, {"policy": p, "seed": 5, "max_fixations": 4}) for img in images for p in ("kernel", "random")]

    def post(client: httpx.AsyncClient, job):
        img, params = job
        return client.post("/v1/detect", params=params, files={"image": ("a.jpg", img, "image/jpeg")})

    sequential, concurrent = sequential_and_concurrent(server, jobs, post)
    assert len(concurrent) == 32
    assert concurrent == sequential
