"""Robustness of a real 2-worker server: bad inputs get the right answer and leave both
workers serving; concurrent answers equal sequential ones across workers; stalled or
oversized uploads do not hold up other requests.

(The API's own handling of each input, in-process, is in ``tests/api``; here the point is
the server process: no worker dies, is replaced or stops answering.)
"""

from __future__ import annotations

import socket
import threading
import time

import httpx
import pytest

from service.api.workers import worker_pids
from tests.serving import sequential_and_concurrent

from .conftest import BODY_LIMIT, WORKERS, LiveServer, assert_healthy
from .corpus import Case, cases, encode, photo

CASES = cases()
CLOSE = {"connection": "close"}
MULTIPART_IDS = ("zero-bytes", "truncated-jpeg", "png-declaring-100000x100000", "cmyk-jpeg", "exif-rotated-6")
"""The cases also sent as multipart in the fast run (all of them in the slow one)."""
PARAMS = [(c, "raw") for c in CASES] + [(c, "multipart") for c in CASES if c.id in MULTIPART_IDS]


def _send(server: LiveServer, case: Case, transport: str) -> httpx.Response:
    with httpx.Client(base_url=server.base, timeout=120, headers=CLOSE) as c:
        if transport == "raw":
            return c.post("/v1/detect", content=case.data, headers={"content-type": case.ctype},
                          params={"max_fixations": 4})
        return c.post("/v1/detect", files={"image": (f"{case.id}.bin", case.data, case.ctype)},
                      data={"max_fixations": "4"})


@pytest.mark.parametrize(("case", "transport"), PARAMS, ids=[f"{c.id}-{t}" for c, t in PARAMS])
def test_bad_input_gets_its_answer_and_the_server_stays_healthy(server, small_jpeg, case, transport):
    r = _send(server, case, transport)
    assert r.status_code == case.status, r.text
    assert r.headers["content-type"].startswith("application/json")
    body = r.json()
    if case.code is None:
        assert isinstance(body["faces"], list)
        if case.check:
            case.check(body)
    else:
        assert set(body) == {"error"} and body["error"]["code"] == case.code, body
    assert_healthy(server, small_jpeg)


def test_32_concurrent_requests_across_workers_match_one_by_one(server):
    # 8 different jobs (4 orientations x 2 policies), each sent 4 times at once, on
    # fresh connections so both workers answer some of them.
    base = photo().resize((128, 120))
    images = [encode(base.rotate(a, expand=True), "JPEG", quality=90) for a in (0, 90, 180, 270)]
    jobs = [(img, {"policy": p, "seed": 3, "max_fixations": 4}) for img in images for p in ("kernel", "random")]

    def post(client: httpx.AsyncClient, job):
        img, params = job
        return client.post("/v1/detect", params=params, content=img, headers={"content-type": "image/jpeg"})

    sequential, concurrent = sequential_and_concurrent(server.base, jobs, post, timeout=180, keepalive=False)
    assert len(concurrent) == 32
    assert concurrent == sequential
    assert worker_pids(server.proc.pid) == server.pids


def _stalled_upload(port: int, declared: int, sent: bytes) -> socket.socket:
    """A connection that declared ``declared`` body bytes, sent ``sent``, and stalls."""
    s = socket.create_connection(("127.0.0.1", port), timeout=30)
    s.sendall(b"POST /v1/detect HTTP/1.1\r\nHost: x\r\nContent-Type: image/jpeg\r\n"
              b"Content-Length: %d\r\n\r\n" % declared + sent)
    return s


def _unanswered(s: socket.socket) -> bool:
    """Nothing has come back on ``s`` yet (no answer, not closed)."""
    s.setblocking(False)
    try:
        s.recv(1)  # data (an answer) or b"" (closed)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        s.setblocking(True)


def test_stalled_uploads_do_not_block_other_requests(server, small_jpeg):
    # Several clients stall mid-upload (more than there are workers, so every worker
    # most likely holds some); meanwhile others are served, and the stalled ones are
    # still waiting afterwards (they were not dropped to make room).
    slow = [_stalled_upload(server.port, 100_000, small_jpeg[:200]) for _ in range(3 * WORKERS)]
    try:
        with httpx.Client(base_url=server.base, timeout=120, headers=CLOSE) as c:
            for _ in range(3 * WORKERS):
                r = c.post("/v1/detect", content=small_jpeg, params={"max_fixations": 3},
                           headers={"content-type": "image/jpeg"})
                assert r.status_code == 200, r.text
                assert c.get("/healthz").status_code == 200
        assert all(_unanswered(s) for s in slow)
    finally:
        for s in slow:
            s.close()
    assert_healthy(server, small_jpeg)


def test_oversized_uploads_do_not_block_other_requests(server, small_jpeg):
    # One client declares a body far over the limit; another streams a chunked body
    # past the limit, slowly. Both get 413 while the others are served.
    declared = _stalled_upload(server.port, 100 * BODY_LIMIT, b"")
    statuses: dict[str, int] = {}

    def chunked() -> None:
        with socket.create_connection(("127.0.0.1", server.port), timeout=60) as s:
            s.sendall(b"POST /v1/detect HTTP/1.1\r\nHost: x\r\nContent-Type: image/png\r\n"
                      b"Transfer-Encoding: chunked\r\n\r\n")
            chunk = b"\0" * 32768
            try:
                for _ in range(2 * BODY_LIMIT // len(chunk) + 2):  # bounded: twice the limit
                    s.sendall(b"%x\r\n%s\r\n" % (len(chunk), chunk))
                    time.sleep(0.01)
            except (BrokenPipeError, ConnectionResetError):
                pass
            data = b""
            while b"\r\n\r\n" not in data:
                try:
                    more = s.recv(65536)
                except (ConnectionResetError, TimeoutError):
                    break
                if not more:
                    break
                data += more
            statuses["chunked"] = int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/1.1 ") else -1

    t = threading.Thread(target=chunked)
    t.start()
    try:
        with httpx.Client(base_url=server.base, timeout=120, headers=CLOSE) as c:
            for _ in range(2 * WORKERS):
                r = c.post("/v1/detect", content=small_jpeg, params={"max_fixations": 3},
                           headers={"content-type": "image/jpeg"})
                assert r.status_code == 200, r.text
        declared.settimeout(60)
        head = declared.recv(65536)
        assert head.startswith(b"HTTP/1.1 413"), head[:200]
    finally:
        t.join(timeout=180)
        declared.close()
    assert not t.is_alive()
    assert statuses.get("chunked") == 413, statuses
    assert_healthy(server, small_jpeg)


@pytest.mark.slow
def test_many_rounds_of_bad_inputs_keep_both_workers(server, small_jpeg):
    # 20 rounds of the whole corpus over both transports, mixed with good requests.
    for _ in range(20):
        for case in CASES:
            for transport in ("raw", "multipart"):
                assert _send(server, case, transport).status_code == case.status
    assert_healthy(server, small_jpeg)
