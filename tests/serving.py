"""Helpers shared by the tests that talk to a real server process."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Awaitable, Callable, Iterator, Sequence

import httpx
import pytest


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def model_dir(tmp: Path) -> Path:
    """The embedded default model when the repo has one, else an untrained one in ``tmp``."""
    from service.eye.model import default_model_dir, untrained_model

    default = default_model_dir()
    if (default / "model.json").is_file():
        return default
    untrained_model().save(tmp / "untrained")
    return tmp / "untrained"


def answer(body: dict) -> dict:
    """A /v1/detect response without its wall-clock times (what must repeat exactly)."""
    body = dict(body)
    body.pop("timings")
    body["fixations"] = [{k: v for k, v in f.items() if k != "ms"} for f in body["fixations"]]
    return body


def wait_ready(base: str, proc: subprocess.Popen, log: Path, timeout_s: float, in_a_row: int = 1) -> None:
    """Poll ``/readyz`` until it answers 200 ``in_a_row`` times; fail the test with the
    server's log if the process exits or ``timeout_s`` passes (a hang guard)."""
    deadline = time.monotonic() + timeout_s
    ok_count = 0
    while ok_count < in_a_row:
        if proc.poll() is not None:
            pytest.fail(f"server exited with {proc.returncode}:\n{log.read_text()}")
        if time.monotonic() > deadline:
            pytest.fail(f"server not ready:\n{log.read_text()}")
        try:
            ok = httpx.get(base + "/readyz", timeout=5, headers={"connection": "close"}).status_code == 200
        except httpx.TransportError:
            ok = False
        ok_count = ok_count + 1 if ok else 0
        time.sleep(0.05 if ok else 0.3)


@contextmanager
def server_process(cmd: Sequence[str], env: dict[str, str], log: Path, cwd: Path) -> Iterator[subprocess.Popen]:
    """Start ``cmd`` with its output in ``log``; terminate it (kill after 30 s) on exit."""
    with open(log, "wb") as out:
        proc = subprocess.Popen(list(cmd), env=env, stdout=out, stderr=subprocess.STDOUT, cwd=cwd)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def sequential_and_concurrent(
    base: str,
    jobs: list,
    post: Callable[[httpx.AsyncClient, object], Awaitable[httpx.Response]],
    copies: int = 4,
    timeout: float = 600,
    keepalive: bool = True,
) -> tuple[list[dict], list[dict]]:
    """The answers to ``jobs`` sent one by one (repeated ``copies`` times) and to
    ``copies`` x ``jobs`` sent all at once; ``post(client, job)`` sends one."""

    async def ask(client: httpx.AsyncClient, job) -> dict:
        r = await post(client, job)
        assert r.status_code == 200, r.text
        return answer(r.json())

    async def run() -> tuple[list, list]:
        limits = httpx.Limits(max_connections=32, max_keepalive_connections=None if keepalive else 0)
        async with httpx.AsyncClient(base_url=base, timeout=timeout, limits=limits) as client:
            sequential = [await ask(client, j) for j in jobs]
            concurrent = await asyncio.gather(*(ask(client, j) for j in jobs * copies))
        return sequential * copies, list(concurrent)

    return asyncio.run(run())
