"""What the service's HTTP layer costs per ``POST /v1/detect``, hot and after a search has
swept the CPU caches -- the test of why the layer costs more in ``overhead.py`` than in a
micro-benchmark.

The app (:func:`service.api.app.create_app`, the shipped model) is driven in-process over
ASGI, no sockets, with the 640 x 480 JPEG of :mod:`overhead`. The engine's answer is
replaced by one computed once at start (``Backend.answer`` returns it at once), so only
the layer runs: middlewares, routing, dependencies, the body read, the hop to the search
thread and back, building and serialising the answer. In ``cold`` blocks the stand-in job
first sweeps a 32 MB array (read it, write every 8th value) as a search's image pyramid
and detector do; in ``hot`` blocks it returns at once. Blocks alternate, and each request
is split into phases by timestamps (the route's entry, the body read, the job's start and
end on the search thread, the answer built). Medians per phase, ms.

Example
-------
::

    python loadtests/layer_cost.py --blocks 4 --requests 150

Writes ``loadtests/results/<tag>.json`` (``--tag`` defaults to ``layer_cost``).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine_info, write_json  # noqa: E402
from overhead import benchmark_jpeg  # noqa: E402

SWEEP_BYTES = 32 * 2**20
"""What a cold block's job sweeps: more than this machine's last-level cache."""
PHASES = ("pre_endpoint", "body_read", "to_job", "from_job", "build", "after_build", "layer_total")
"""The phases reported: before the route, reading the body, until the job starts on its
thread, from its end until the route has it, building the answer, serialising and sending
it through the middlewares; and their sum (the request's wall time minus the job's)."""


def request_scope(path: str, body: bytes) -> dict[str, Any]:
    """An ASGI HTTP scope of ``POST path`` with a raw JPEG body and ``trace=true``."""
    return {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
        "scheme": "http", "path": path, "raw_path": path.encode(), "query_string": b"trace=true",
        "root_path": "", "client": ("127.0.0.1", 50000), "server": ("127.0.0.1", 8000), "state": {},
        "headers": [(b"host", b"127.0.0.1"), (b"content-type", b"image/jpeg"),
                    (b"content-length", str(len(body)).encode())],
    }


async def post(app: Any, body: bytes) -> list[dict]:
    """One ``POST /v1/detect`` through ``app``; the ASGI messages it sent."""
    sent = False

    async def receive() -> dict:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        await asyncio.Event().wait()  # no disconnect: wait until cancelled
        return {"type": "http.disconnect"}

    out: list[dict] = []

    async def send(message: dict) -> None:
        out.append(message)

    await app(request_scope("/v1/detect", body), receive, send)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the hot / cold blocks and write their medians."""
    from service.api import detect_routes
    from service.api.app import create_app
    from service.commandline import limit_threads
    from service.engine.backend import Backend, SearchRequest
    from service.eye.results import SearchOptions

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--blocks", type=int, default=4, help="blocks of each kind, alternating hot, cold")
    p.add_argument("--requests", type=int, default=150, help="requests per block (the first 20 not counted)")
    p.add_argument("--tag", default="layer_cost")
    args = p.parse_args(argv)
    if args.blocks < 1 or args.requests <= 20:
        p.error("--blocks must be >= 1 and --requests > 20")
    limit_threads(1)
    data, source = benchmark_jpeg()
    marks: dict[str, float] = {}
    sweep = np.ones(SWEEP_BYTES // 8)
    cold = [False]
    app = create_app()

    real_answer = Backend.answer
    real_read, real_response = detect_routes.read_upload, detect_routes.detect_response

    async def read_upload(request: Any, params: Any) -> Any:
        marks.setdefault("route", time.perf_counter())
        got = await real_read(request, params)
        marks["read"] = time.perf_counter()
        return got

    def detect_response(*a: Any) -> Any:
        marks["back"] = time.perf_counter()
        body = real_response(*a)
        marks["built"] = time.perf_counter()
        return body

    async def run() -> dict[str, list[dict[str, float]]]:
        rows: dict[str, list[dict[str, float]]] = {"hot": [], "cold": []}
        async with app.router.lifespan_context(app):
            state = app.state.service
            backend = state.backends.get(state.backends.default)
            answer = real_answer(backend, data, SearchRequest("mipomdp", SearchOptions(trace=True)), state.limits)

            def stand_in(self: Backend, *a: Any, **k: Any) -> Any:
                marks["job_start"] = time.perf_counter()
                if cold[0]:
                    sweep.sum()
                    sweep[::8] += 1.0
                marks["job_end"] = time.perf_counter()
                return answer

            Backend.answer = stand_in  # type: ignore[method-assign]
            detect_routes.read_upload, detect_routes.detect_response = read_upload, detect_response
            try:
                for b in range(2 * args.blocks):
                    kind = "cold" if b % 2 else "hot"
                    cold[0] = kind == "cold"
                    for i in range(args.requests):
                        marks.clear()
                        t0 = time.perf_counter()
                        out = await post(app, data)
                        t1 = time.perf_counter()
                        if out[0]["status"] != 200:
                            raise RuntimeError(f"status {out[0]['status']}: {out[1].get('body', b'')[:200]!r}")
                        if i < 20:
                            continue
                        m = marks
                        rows[kind].append({
                            "pre_endpoint": m["route"] - t0, "body_read": m["read"] - m["route"],
                            "to_job": m["job_start"] - m["read"], "from_job": m["back"] - m["job_end"],
                            "build": m["built"] - m["back"], "after_build": t1 - m["built"],
                            "layer_total": (t1 - t0) - (m["job_end"] - m["job_start"]),
                        })
                    print(f"  block {b + 1}/{2 * args.blocks} ({kind})", flush=True)
            finally:
                Backend.answer = real_answer  # type: ignore[method-assign]
                detect_routes.read_upload, detect_routes.detect_response = real_read, real_response
        return rows

    before = machine_info()
    rows = asyncio.run(run())
    med = {kind: {k: round(float(np.median([r[k] for r in rs])) * 1000.0, 3) for k in PHASES}
           for kind, rs in rows.items()}
    summary = {
        "tag": args.tag,
        "command": "python loadtests/layer_cost.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "image": {"source": source, "bytes": len(data)},
        "requests_per_kind": {k: len(v) for k, v in rows.items()},
        "sweep_bytes": SWEEP_BYTES,
        "machine_before": before,
        "machine_after": machine_info(),
        "median_ms": med,
        "cold_minus_hot_ms": {k: round(med["cold"][k] - med["hot"][k], 3) for k in PHASES},
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_json(RESULTS / f"{args.tag}.json", summary)
    print(f"wrote loadtests/results/{args.tag}.json")
    for k in PHASES:
        print(f"  {k:14} hot {med['hot'][k]:7.3f}  cold {med['cold'][k]:7.3f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
