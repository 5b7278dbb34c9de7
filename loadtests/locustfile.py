"""Locust load profile of the digital-eye API: weighted detect / visualize / health tasks.

Run it through ``loadtests/run.py`` (which starts the server, fixes users, spawn rate and
duration, and summarises), or by hand against a server on this machine::

    locust -f loadtests/locustfile.py --headless -u 8 -r 4 -t 30s --host http://127.0.0.1:8000

Tasks (request names in locust's statistics):

``detect mipomdp``
    ``POST /v1/detect?method=mipomdp`` with a real JPEG as the raw body.
``detect full``
    ``POST /v1/detect?method=full``, the whole-image scan, same images.
``visualize``
    ``POST /v1/detect/visualize`` as ``multipart/form-data`` (the other upload path).
``healthz``
    ``GET /healthz``.

The images are GENKI-SZSL JPEGs of three size classes (see ``loadtests/common.py``),
generated stand-ins when the dataset is absent. Every user picks them from its own seeded
generator.

Environment (all optional):

``DE_LOAD_MIX``
    Task weights, e.g. ``mipomdp=6,full=2,visualize=1,health=1`` (the default);
    ``mipomdp=1`` runs only that task.
``DE_LOAD_RECORDS``
    CSV path: one row per request with the client-observed latency and, for detect,
    the server's ``timings`` (decode, search, total) -- written when locust quits.
``DE_LOAD_MAX_REQUESTS``
    Stop after this many requests whatever the run time (default 200000).
``DE_LOAD_PER_CLASS``
    Images per size class (default 8).
``DE_LOAD_TRACE``
    ``true``/``false``: the ``trace`` option of the detect requests (default: the API's).
``DE_LOAD_KEEPALIVE``
    ``1`` to keep each user's connection open. Default ``0``: every request says
    ``Connection: close`` and comes on a new connection, so the kernel spreads requests
    over the uvicorn workers; with a few long-lived connections one worker can end up
    with most of them while the other idles.

Only loopback hosts are accepted (``--host http://127.0.0.1:...``).
"""

from __future__ import annotations

import csv
import json
import os
import random
import sys
import time
from pathlib import Path
from typing import Any, Callable

import gevent
from locust import FastHttpUser, constant, events

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DEFAULT_MIX, check_loopback, load_images, multipart  # noqa: E402

RECORD_FIELDS = ("t_s", "name", "size_class", "image", "ok", "status", "client_ms",
                 "decode_ms", "search_ms", "total_ms", "n_fixations")

IMAGES = load_images(int(os.environ.get("DE_LOAD_PER_CLASS", "8")))
MAX_REQUESTS = int(os.environ.get("DE_LOAD_MAX_REQUESTS", "200000"))
TRACE = os.environ.get("DE_LOAD_TRACE")
KEEPALIVE = os.environ.get("DE_LOAD_KEEPALIVE", "0") == "1"
_CONN = {} if KEEPALIVE else {"Connection": "close"}
RECORDS: list[tuple[Any, ...]] = []
_T0 = time.perf_counter()
_stopping = False


def parse_mix(text: str) -> dict[str, int]:
    """``"mipomdp=6,full=2"`` -> ``{"mipomdp": 6, "full": 2}``.

    Raises
    ------
    ValueError
        For an unknown task name or a negative weight.
    """
    mix: dict[str, int] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, weight = part.partition("=")
        if name not in TASKS:
            raise ValueError(f"unknown task {name!r} in DE_LOAD_MIX; known: {', '.join(TASKS)}")
        w = int(weight or 1)
        if w < 0:
            raise ValueError(f"negative weight for {name}")
        if w:
            mix[name] = w
    if not mix:
        raise ValueError("DE_LOAD_MIX selects no task")
    return mix


def _record(user: "EyeUser", name: str, image: Any, resp: Any, ok: bool, body: dict | None) -> None:
    global _stopping
    timings = (body or {}).get("timings") or {}
    RECORDS.append((
        round(time.perf_counter() - _T0, 4),
        name,
        getattr(image, "size_class", ""),
        getattr(image, "name", ""),
        int(ok),
        resp.status_code,
        round(float(resp.request_meta["response_time"]), 3),
        timings.get("decode_ms", ""),
        timings.get("search_ms", ""),
        timings.get("total_ms", ""),
        (body or {}).get("n_fixations", ""),
    ))
    if len(RECORDS) >= MAX_REQUESTS and not _stopping:
        _stopping = True
        runner = user.environment.runner
        if runner is not None:
            gevent.spawn(runner.quit)


def _detect(method: str) -> Callable[["EyeUser"], None]:
    def task(user: "EyeUser") -> None:
        image = user.rng.choice(IMAGES)
        params = f"method={method}" + (f"&trace={TRACE}" if TRACE else "")
        name = f"detect {method}"
        with user.client.post(f"/v1/detect?{params}", data=image.data, name=name,
                              headers={"Content-Type": "image/jpeg", **_CONN}, catch_response=True) as resp:
            body = None
            ok = resp.status_code == 200
            if ok:
                try:
                    body = json.loads(resp.content)
                    ok = body.get("method") == method and isinstance(body.get("faces"), list)
                except ValueError:
                    ok = False
            if ok:
                resp.success()
            else:
                resp.failure(f"{resp.status_code}: {(resp.text or '')[:200]}")
        _record(user, name, image, resp, ok, body)

    task.__name__ = f"detect_{method}"
    return task


def _visualize(user: "EyeUser") -> None:
    image = user.rng.choice(IMAGES)
    body, ctype = multipart({"reconstruction": "true"}, "image", image.name, image.data)
    with user.client.post("/v1/detect/visualize", data=body, name="visualize",
                          headers={"Content-Type": ctype, **_CONN}, catch_response=True) as resp:
        ok = resp.status_code == 200 and (resp.content or b"")[:8] == b"\x89PNG\r\n\x1a\n"
        if ok:
            resp.success()
        else:
            resp.failure(f"{resp.status_code}: {(resp.text or '')[:200]}")
    _record(user, "visualize", image, resp, ok, None)


def _health(user: "EyeUser") -> None:
    with user.client.get("/healthz", name="healthz", headers=_CONN, catch_response=True) as resp:
        ok = resp.status_code == 200
        if ok:
            resp.success()
        else:
            resp.failure(f"{resp.status_code}")
    _record(user, "healthz", None, resp, ok, None)


TASKS: dict[str, Callable[["EyeUser"], None]] = {
    "mipomdp": _detect("mipomdp"),
    "full": _detect("full"),
    "visualize": _visualize,
    "health": _health,
}
MIX = parse_mix(os.environ.get("DE_LOAD_MIX", DEFAULT_MIX))


class EyeUser(FastHttpUser):
    """A client that sends requests back to back (closed loop, no think time)."""

    wait_time = constant(0)
    network_timeout = 120.0
    connection_timeout = 30.0
    tasks = {TASKS[name]: weight for name, weight in MIX.items()}
    _seq = 0

    def on_start(self) -> None:
        """Check the target is loopback; seed this user's image choice."""
        check_loopback(self.host or "")
        EyeUser._seq += 1
        self.rng = random.Random(1000 + EyeUser._seq)


@events.quitting.add_listener
def _write_records(environment: Any, **_: Any) -> None:
    path = os.environ.get("DE_LOAD_RECORDS")
    if not path:
        return
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(RECORD_FIELDS)
        w.writerows(RECORDS)
