"""The floor under :mod:`overhead`: what the same 640 x 480 JPEG costs over HTTP on a bare
FastAPI app that only decodes it, with none of the service's layers.

The bare app (this file, ``--serve PORT``) has one route, ``POST /decode``: it reads the raw
body, decodes it with the service's own :func:`~service.engine.decode.decode_image` on a
thread (as the service does, off the event loop), and answers a constant, pre-serialised
JSON body -- no middleware (request id, access log, metrics, body limit), no dependencies
(API key, options), no validation, no search. It runs on uvicorn with the same HTTP
parser and event loop as ``digital-eye serve`` (httptools, uvloop). The client is
:class:`overhead.StdlibClient`, interleaved request by request with the same decode
in-process, single-threaded.

What it answers: ``wall(HTTP + decode)`` on this bare app is a lower bound on
``overhead.py``'s ``client - in-process search`` for any FastAPI service that decodes with
this decoder on a thread; ``bare_http_ms`` (the same round trip minus the in-process
decode) is the part no route code can remove.

Example
-------
::

    python loadtests/overhead_floor.py --requests 300

Writes ``loadtests/results/<tag>.json`` (``--tag`` defaults to ``overhead_floor``).
Traffic to 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from fastapi import FastAPI, Request, Response

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, check_loopback, free_port, machine_info, percentiles, write_json  # noqa: E402
from overhead import TARGET_MS, StdlibClient, benchmark_jpeg  # noqa: E402

ANSWER = b'{"faces":[]}'
"""The bare routes' constant answer."""
ROUTES = ("/echo", "/hop", "/decode")
"""Timed in this order for each image: read the body and answer; the same plus an empty
job on the thread; the same with the decode as the job."""


def bare_app() -> FastAPI:
    """The bare app: ``POST /decode`` (raw body -> decode on a thread -> constant JSON)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    from service.engine.decode import ImageLimits, decode_image

    app = FastAPI()
    pool = ThreadPoolExecutor(1)
    limits = ImageLimits()

    @app.post("/decode")
    async def decode(request: Request) -> Response:
        data = await request.body()
        img = await asyncio.get_running_loop().run_in_executor(pool, decode_image, data, limits)
        del img
        return Response(ANSWER, media_type="application/json")

    @app.post("/echo")
    async def echo(request: Request) -> Response:
        await request.body()
        return Response(ANSWER, media_type="application/json")

    @app.post("/hop")
    async def hop(request: Request) -> Response:
        await request.body()
        await asyncio.get_running_loop().run_in_executor(pool, int)
        return Response(ANSWER, media_type="application/json")

    return app


def serve(port: int) -> None:
    """Run :func:`bare_app` on ``127.0.0.1:port`` (uvicorn, httptools, uvloop), one thread."""
    import uvicorn

    from service.commandline import limit_threads

    limit_threads(1)
    uvicorn.run(bare_app(), host="127.0.0.1", port=port, http="httptools", loop="uvloop",
                log_level="warning", access_log=False)


def wait_ready(client: StdlibClient, data: bytes, timeout_s: float = 60.0) -> None:
    """Until the bare server answers (raises after ``timeout_s``)."""
    end = time.monotonic() + timeout_s
    while True:
        try:
            status, _ = client.post("/decode", data, "image/jpeg")
            if status == 200:
                return
        except OSError:
            client.close()
        if time.monotonic() > end:
            raise RuntimeError("the bare server did not start")
        time.sleep(0.2)


def main(argv: list[str] | None = None) -> int:
    """Run the floor benchmark and write its JSON."""
    from service.commandline import limit_threads
    from service.engine.decode import ImageLimits, decode_image

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--requests", type=int, default=300)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--tag", default="overhead_floor")
    p.add_argument("--serve", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.serve is not None:
        serve(args.serve)
        return 0
    if args.requests < 1:
        p.error("--requests must be >= 1")
    limit_threads(1)
    data, source = benchmark_jpeg()
    limits = ImageLimits()
    port = free_port()
    proc = subprocess.Popen([sys.executable, __file__, "--serve", str(port)])  # serve() limits its threads
    before = machine_info()
    rows = []
    try:
        client = StdlibClient(check_loopback(f"http://127.0.0.1:{port}"))
        wait_ready(client, data)
        for i in range(args.warmup + args.requests):
            t = time.perf_counter()
            decode_image(data, limits)
            decode_ms = (time.perf_counter() - t) * 1000.0
            walls = []
            for path in ROUTES:
                t = time.perf_counter()
                status, raw = client.post(path, data, "image/jpeg")
                json.loads(raw)
                walls.append((time.perf_counter() - t) * 1000.0)
                if status != 200:
                    raise RuntimeError(f"request {i} {path}: {status} {raw[:200]!r}")
            if i >= args.warmup:
                rows.append((decode_ms, *walls))
        client.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    dec = np.array([r[0] for r in rows])
    echo = np.array([r[1] for r in rows])
    hop = np.array([r[2] for r in rows])
    wall = np.array([r[3] for r in rows])
    summary = {
        "tag": args.tag,
        "command": "python loadtests/overhead_floor.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "image": {"source": source, "bytes": len(data)},
        "requests": len(rows),
        "client": "stdlib",
        "threads": 1,
        "machine_before": before,
        "machine_after": machine_info(),
        "median_ms": {
            "in_process_decode": round(float(np.median(dec)), 3),
            "echo": round(float(np.median(echo)), 3),
            "hop": round(float(np.median(hop)), 3),
            "bare_http_plus_decode": round(float(np.median(wall)), 3),
            "bare_http": round(float(np.median(wall - dec)), 3),
        },
        "percentiles_ms": {"in_process_decode": percentiles(dec), "echo": percentiles(echo),
                           "hop": percentiles(hop), "bare_http_plus_decode": percentiles(wall)},
        "target_ms": TARGET_MS,
        "floor_under_target": bool(np.median(wall) <= TARGET_MS),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_json(RESULTS / f"{args.tag}.json", summary)
    print(f"wrote loadtests/results/{args.tag}.json")
    for k, v in summary["median_ms"].items():
        print(f"  median {k:24} {v:8.3f} ms")
    print(f"  the floor (bare HTTP + decode) against the {TARGET_MS} ms target: "
          f"{'under' if summary['floor_under_target'] else 'OVER'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
