"""HTTP + decode overhead: the client-observed latency of ``POST /v1/detect`` for a 640 x 480
JPEG against the in-process engine time of the same search.

One process does both, interleaved request by request so that a change in the shared
machine's load hits both series alike: it calls ``service.eye.search.search`` on the
decoded gray image (the same model, the same detector spec, default options), then sends
the same JPEG to a 1-worker server (``digital-eye serve --workers 1``, keep-alive
connection, raw body) and reads the answer. Medians are reported; the server's
``timings`` split the rest into decode, search and the remainder.

The client is the standard library's ``http.client`` on one keep-alive connection by
default (``--client stdlib``): the thinnest HTTP/1.1 client Python has, so that what is
measured is the service, not a client library. ``--client httpx`` measures what a user of
httpx sees (its own CPU per request was 1.2-2.5 ms more in the runs of
loadtests/README.md). Both search single-threaded by default (``--threads 1``: OpenCV's,
OpenMP's and BLAS's pools at 1 in this process, ``OPENCV_FOR_THREADS_NUM`` and the
service's own ``DIGITAL_EYE_NATIVE_THREADS`` in the server's environment), the project's headline for speed (with
more threads, this process's OpenCV pool may still be spinning after its search when the
request starts, competing with the server for a 2-core machine's cores: a guess, not
tested). :mod:`overhead_floor` measures the floor under this benchmark: the same request
on a bare FastAPI app that only decodes.

On a shared machine wall times stretch with everybody else's load, so the same pairs are
also measured in CPU time (``/proc/<pid>/task/*/schedstat``, ns): the in-process search,
the server process for the whole request, and this client for sending and reading it.
CPU time does not stretch with the load, so its overhead is the one to compare with the
target when the machine is busy.

Example
-------
::

    python loadtests/overhead.py --requests 100
    python loadtests/overhead.py --requests 100 --client httpx --tag overhead_httpx

Writes ``loadtests/results/<tag>.json`` and ``loadtests/results/<tag>_requests.csv``
(``--tag`` defaults to ``overhead``). Bounded by ``--requests``; traffic to 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (  # noqa: E402
    GENKI_DIR,
    RESULTS,
    Server,
    check_loopback,
    cpu_ns,
    default_model_dir,
    generated_jpeg,
    machine_info,
    percentiles,
    write_json,
)

SIZE = (640, 480)
"""(width, height) of the benchmark image."""
TARGET_MS = 2.0
"""Largest allowed p50 of client latency minus in-process search time, ms."""


def benchmark_jpeg() -> tuple[bytes, str]:
    """A 640 x 480 JPEG of a face: scikit-image's astronaut resized, else a GENKI image
    upscaled, else a generated stand-in. Returns the bytes and where they came from."""
    from PIL import Image

    def jpeg(im: "Image.Image") -> bytes:
        buf = io.BytesIO()
        im.convert("RGB").resize(SIZE, Image.Resampling.BICUBIC).save(buf, "JPEG", quality=90)
        return buf.getvalue()

    try:
        from skimage import data

        return jpeg(Image.fromarray(data.astronaut())), "scikit-image astronaut, resized to 640x480"
    except ImportError:
        pass
    first = GENKI_DIR / "images" / "file0001.jpg"
    if first.is_file():
        return jpeg(Image.open(first)), "GENKI file0001.jpg, upscaled to 640x480"
    return generated_jpeg(*SIZE), "generated 640x480"


class StdlibClient:
    """``POST`` on one keep-alive ``http.client`` connection; returns (status, body bytes)."""

    def __init__(self, base: str) -> None:
        import http.client
        from urllib.parse import urlsplit

        u = urlsplit(base)
        self.conn = http.client.HTTPConnection(u.hostname, u.port, timeout=120)

    def post(self, path: str, data: bytes, content_type: str) -> tuple[int, bytes]:
        # http.client sets TCP_NODELAY: the body does not wait for the headers' ACK
        self.conn.request("POST", path, body=data, headers={"Content-Type": content_type})
        r = self.conn.getresponse()
        return r.status, r.read()

    def close(self) -> None:
        self.conn.close()


class HttpxClient:
    """The same ``POST`` with httpx (what a user of httpx sees)."""

    def __init__(self, base: str) -> None:
        import httpx

        self.client = httpx.Client(base_url=base, timeout=120)

    def post(self, path: str, data: bytes, content_type: str) -> tuple[int, bytes]:
        r = self.client.post(path, content=data, headers={"content-type": content_type})
        return r.status_code, r.content

    def close(self) -> None:
        self.client.close()


CLIENTS = {"stdlib": StdlibClient, "httpx": HttpxClient}
"""``--client`` choices."""


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; exit code 1 if the p50 overhead is over :data:`TARGET_MS`."""
    import json

    from service.commandline import limit_threads
    from service.engine.decode import ImageLimits, decode_image
    from service.eye.detectors import PerThreadDetector
    from service.eye.model import EyeModel
    from service.eye.model import default_model_dir as embedded_model_dir
    from service.eye.results import SearchOptions
    from service.eye.search import search

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--requests", type=int, default=100)
    p.add_argument("--warmup", type=int, default=5, help="pairs run first and not counted")
    p.add_argument("--trace", choices=("true", "false"), default="true", help="the request's trace option")
    p.add_argument("--model", type=Path, default=None)
    p.add_argument("--tag", default="overhead")
    p.add_argument("--client", choices=sorted(CLIENTS), default="stdlib",
                   help="the HTTP client: the standard library's http.client (default) or httpx")
    p.add_argument("--threads", type=int, default=1,
                   help="OpenCV/OpenMP/BLAS threads of the in-process search and of the server (default 1)")
    args = p.parse_args(argv)
    if args.requests < 1:
        p.error("--requests must be >= 1")
    if args.threads < 1:
        p.error("--threads must be >= 1")
    limit_threads(args.threads)
    # the worker sets its OpenMP/BLAS pools itself from DIGITAL_EYE_NATIVE_THREADS (an
    # OMP_NUM_THREADS given here would be overwritten by it), unless the caller's environment
    # sets it (loadtests/README.md runs it at 0 and 1); OpenCV's pool from its own variable
    native = os.environ.get("DIGITAL_EYE_NATIVE_THREADS", str(args.threads))
    threads_env = {"DIGITAL_EYE_NATIVE_THREADS": native, "OPENCV_FOR_THREADS_NUM": str(args.threads)}

    data, source = benchmark_jpeg()
    model_dir = args.model or default_model_dir() or embedded_model_dir()
    model = EyeModel.load(model_dir)
    detector = PerThreadDetector(model.detector).get()
    gray = decode_image(data, ImageLimits()).gray
    options = SearchOptions(trace=args.trace == "true")
    rows: list[dict[str, Any]] = []
    before = machine_info()
    with Server(workers=1, model_dir=model_dir, env=threads_env) as server:
        client = CLIENTS[args.client](check_loopback(server.base))
        info = server.info()
        me, srv = os.getpid(), server.proc.pid
        for i in range(args.warmup + args.requests):
            c0 = cpu_ns(me)
            t = time.perf_counter()
            result = search(gray, model, detector, options)
            engine_ms = (time.perf_counter() - t) * 1000.0
            engine_cpu = (cpu_ns(me) - c0) / 1e6
            s0, c0 = cpu_ns(srv), cpu_ns(me)
            t = time.perf_counter()
            status, raw = client.post(f"/v1/detect?trace={args.trace}", data, "image/jpeg")
            body = json.loads(raw)  # a client reads the answer
            client_ms = (time.perf_counter() - t) * 1000.0
            client_cpu, server_cpu = (cpu_ns(me) - c0) / 1e6, (cpu_ns(srv) - s0) / 1e6
            if status != 200:
                raise RuntimeError(f"request {i}: {status} {raw[:300]!r}")
            if body["n_fixations"] != result.n_fixations:
                raise RuntimeError(f"request {i}: the server made {body['n_fixations']} fixations, "
                                   f"in-process {result.n_fixations}: not the same search")
            if i >= args.warmup:
                tm = body["timings"]
                rows.append({"engine_ms": engine_ms, "client_ms": client_ms, "decode_ms": tm["decode_ms"],
                             "search_ms": tm["search_ms"], "total_ms": tm["total_ms"],
                             "engine_cpu_ms": engine_cpu, "server_cpu_ms": server_cpu,
                             "client_cpu_ms": client_cpu, "response_bytes": len(raw)})
            if (i + 1) % 10 == 0:
                print(f"  {i + 1}/{args.warmup + args.requests} pairs", flush=True)
        client.close()

    col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    med = {k: float(np.median(v)) for k, v in col.items()}
    overhead = med["client_ms"] - med["engine_ms"]
    summary = {
        "tag": args.tag,
        "command": "python loadtests/overhead.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "image": {"source": source, "width": SIZE[0], "height": SIZE[1], "bytes": len(data)},
        "model": {"name": info["model"]["name"], "version": info["model"]["version"]},
        "requests": len(rows),
        "trace": args.trace,
        "client": args.client,
        "threads": args.threads,
        "n_fixations": int(result.n_fixations),
        "machine_before": before,
        "machine_after": machine_info(),
        "median_ms": {k: round(v, 3) for k, v in med.items() if k != "response_bytes"},
        "percentiles_ms": {k: percentiles(v) for k, v in col.items() if k != "response_bytes"},
        "response_bytes": int(med["response_bytes"]),
        "overhead_ms_p50": {
            "client_minus_engine": round(overhead, 3),
            "paired_client_minus_engine": round(float(np.median(col["client_ms"] - col["engine_ms"])), 3),
            "server_decode": round(med["decode_ms"], 3),
            "server_search_minus_engine": round(med["search_ms"] - med["engine_ms"], 3),
            "server_total_minus_decode_search": round(float(np.median(col["total_ms"] - col["decode_ms"] - col["search_ms"])), 3),
            "client_minus_server_total": round(float(np.median(col["client_ms"] - col["total_ms"])), 3),
        },
        "cpu_overhead_ms_p50": {
            "server_cpu_minus_engine_cpu": round(med["server_cpu_ms"] - med["engine_cpu_ms"], 3),
            "paired_server_cpu_minus_engine_cpu": round(float(np.median(col["server_cpu_ms"] - col["engine_cpu_ms"])), 3),
            "client_cpu": round(med["client_cpu_ms"], 3),
        },
        "target_ms": TARGET_MS,
        "target_met": overhead <= TARGET_MS,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"{args.tag}_requests.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_json(RESULTS / f"{args.tag}.json", summary)
    print(f"wrote loadtests/results/{args.tag}.json")
    for k, v in summary["median_ms"].items():
        print(f"  median {k:10} {v:9.2f} ms")
    for k, v in summary["overhead_ms_p50"].items():
        print(f"  overhead {k:34} {v:8.2f} ms")
    for k, v in summary["cpu_overhead_ms_p50"].items():
        print(f"  cpu overhead {k:30} {v:8.2f} ms")
    print(f"  target <= {TARGET_MS} ms: {'met' if summary['target_met'] else 'MISSED'}")
    return 0 if summary["target_met"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
