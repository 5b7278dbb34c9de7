"""Soak: a bounded stream of mixed requests against a 2-worker server while each worker's
resident memory (RSS) is sampled; after warm-up it must stay flat (< 10 % growth).

The mix covers every path that allocates: the foveated search and the full scan on GENKI
JPEGs of three sizes (raw and multipart uploads, with and without the trace), the drawing
route, bad inputs that fail at different stages (empty, text, truncated JPEG, a PNG
declaring 100000 x 100000 pixels, a 1 x 1 image, a 20000 x 10 strip, a GIF), and the
cheap routes (health, info, metrics). Every answer's status is checked against what that
request must get.

Example
-------
::

    python loadtests/soak.py --requests 20000 --concurrency 4

Writes ``loadtests/results/<tag>_samples.csv`` (time, requests done, worker, RSS),
``loadtests/results/<tag>_summary.json`` and ``docs/figures/<tag>_rss.png``; ``--tag``
defaults to ``soak``. Stops after ``--requests`` requests or ``--max-seconds``, whichever
comes first; all traffic goes to the server it starts on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import io
import random
import struct
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (  # noqa: E402
    FIGURES,
    RESULTS,
    Server,
    check_loopback,
    load_images,
    machine_info,
    multipart,
    percentiles,
    rss_bytes,
    write_json,
)

GROWTH_LIMIT = 0.10
"""Largest allowed RSS growth of a worker after warm-up (fraction)."""


@dataclass(frozen=True)
class Req:
    """One kind of request and the status it must get."""

    kind: str
    method: str
    path: str
    body: bytes | None
    ctype: str | None
    expect: int
    weight: int


def _png_header(width: int, height: int) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))


def _encoded(size: tuple[int, int], fmt: str, **kw: Any) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("L", size, 128).save(buf, fmt, **kw)
    return buf.getvalue()


def request_mix(per_class: int = 8) -> list[Req]:
    """The soak's requests with their weights (see the module docstring): about 40 %
    searches (mipomdp 3 : full 1 : multipart 1, visualize on the small images), 25 %
    bad inputs, 35 % health/info/metrics."""
    images = load_images(per_class)
    reqs: list[Req] = []
    for im in images:
        reqs.append(Req(f"mipomdp-{im.size_class}", "POST", "/v1/detect", im.data, "image/jpeg", 200, 3))
        reqs.append(Req("full", "POST", "/v1/detect?method=full", im.data, "image/jpeg", 200, 1))
        body, ctype = multipart({"trace": "false", "max_faces": "2"}, "image", im.name, im.data)
        reqs.append(Req("mipomdp-multipart", "POST", "/v1/detect", body, ctype, 200, 1))
        if im.size_class == "S":
            reqs.append(Req("visualize", "POST", "/v1/detect/visualize", im.data, "image/jpeg", 200, 1))
    jpeg = images[0].data
    bad = [
        ("empty", b"", "image/jpeg", 422),
        ("text", b"not an image\n" * 20, "image/png", 415),
        ("truncated-jpeg", jpeg[: len(jpeg) // 2], "image/jpeg", 422),
        ("png-bomb-header", _png_header(100_000, 100_000), "image/png", 413),
        ("1x1", _encoded((1, 1), "PNG"), "image/png", 422),
        ("strip-20000x10", _encoded((20_000, 10), "PNG"), "image/png", 422),
        ("gif", _encoded((64, 64), "GIF"), "image/gif", 415),
    ]
    n_images = len(images)
    for kind, body, ctype, status in bad:
        reqs.append(Req(kind, "POST", "/v1/detect", body, ctype, status, n_images // 2))
    reqs.append(Req("healthz", "GET", "/healthz", None, None, 200, 2 * n_images))
    reqs.append(Req("info", "GET", "/v1/info", None, None, 200, n_images))
    reqs.append(Req("metrics", "GET", "/metrics", None, None, 200, n_images))
    return reqs


async def _soak(base: str, server: Server, reqs: list[Req], n_requests: int, concurrency: int,
                max_seconds: float, sample_every_s: float, seed: int) -> dict[str, Any]:
    import httpx
    from tqdm import tqdm

    check_loopback(base)
    rng = random.Random(seed)
    plan = rng.choices(reqs, weights=[r.weight for r in reqs], k=n_requests)
    pids = server.worker_pids()
    samples: list[tuple[float, int, int, int]] = []
    latencies: dict[str, list[float]] = {}
    unexpected: list[dict[str, Any]] = []
    done = 0
    next_index = 0
    t0 = time.monotonic()
    deadline = t0 + max_seconds
    bar = tqdm(total=n_requests, desc="soak", unit="req", mininterval=2.0)

    def sample() -> None:
        now = time.monotonic() - t0
        for pid in pids:
            try:
                samples.append((round(now, 2), done, pid, rss_bytes(pid)))
            except (OSError, RuntimeError):
                samples.append((round(now, 2), done, pid, -1))  # the worker is gone

    async def sampler() -> None:
        while True:
            sample()
            await asyncio.sleep(sample_every_s)

    async def worker(client: httpx.AsyncClient) -> None:
        nonlocal done, next_index
        while next_index < len(plan) and time.monotonic() < deadline:
            r = plan[next_index]
            next_index += 1
            headers = {"content-type": r.ctype} if r.ctype else None
            t = time.perf_counter()
            try:
                resp = await client.request(r.method, r.path, content=r.body, headers=headers)
                status = resp.status_code
            except httpx.HTTPError as e:
                status = -1
                resp = None
                detail = repr(e)
            latencies.setdefault(r.kind, []).append((time.perf_counter() - t) * 1000.0)
            if status != r.expect:
                if len(unexpected) < 50:
                    unexpected.append({"kind": r.kind, "expected": r.expect, "status": status,
                                       "body": (resp.text[:200] if resp is not None else detail)})
                else:
                    unexpected.append({"kind": r.kind, "status": status})
            done += 1
            bar.update(1)

    # No keep-alive: a new connection per request, so the kernel spreads them over the
    # workers (a few long-lived connections could all land on one worker).
    limits = httpx.Limits(max_connections=concurrency, max_keepalive_connections=0)
    async with httpx.AsyncClient(base_url=base, timeout=120, limits=limits) as client:
        sampling = asyncio.create_task(sampler())
        try:
            await asyncio.gather(*(worker(client) for _ in range(concurrency)))
        finally:
            sampling.cancel()
    sample()
    bar.close()
    return {"samples": samples, "latencies": latencies, "unexpected": unexpected, "done": done,
            "elapsed_s": time.monotonic() - t0, "pids": pids, "pids_after": server.worker_pids()}


def analyse(samples: list[tuple[float, int, int, int]], pids: list[int], warmup: int) -> dict[str, Any]:
    """Per worker: RSS at the end of warm-up, at the end, the growth between, the peak,
    and the slope after warm-up (MB per 10,000 requests, least squares).

    The end-of-warm-up value is the median of the samples taken while requests
    ``warmup .. warmup + 5 %`` ran; the end value the median of the last 5 % of requests.
    """
    out: dict[str, Any] = {}
    total = max(s[1] for s in samples) if samples else 0
    span = max(1, int(0.05 * total))
    for pid in pids:
        rows = np.array([(s[1], s[3]) for s in samples if s[2] == pid and s[3] > 0], dtype=float)
        if rows.size == 0:
            out[str(pid)] = {"error": "no samples"}
            continue
        n, rss = rows[:, 0], rows[:, 1] / 2**20
        start_sel = (n >= warmup) & (n <= warmup + span)
        end_sel = n >= total - span
        start = float(np.median(rss[start_sel])) if start_sel.any() else float(rss[0])
        end = float(np.median(rss[end_sel])) if end_sel.any() else float(rss[-1])
        after = n >= warmup
        slope = float(np.polyfit(n[after], rss[after], 1)[0] * 10_000) if after.sum() >= 3 else float("nan")
        out[str(pid)] = {
            "rss_first_mb": round(float(rss[0]), 1),
            "rss_after_warmup_mb": round(start, 1),
            "rss_end_mb": round(end, 1),
            "rss_peak_mb": round(float(rss.max()), 1),
            "growth_after_warmup": round((end - start) / start, 4),
            "slope_mb_per_10k_requests": round(slope, 2),
        }
    return out


def plot(summary: dict[str, Any], samples: list[tuple[float, int, int, int]], path: Path) -> None:
    """RSS of each worker against requests done, with the warm-up mark and the 10 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    warmup = summary["config"]["warmup_requests"]
    for i, pid in enumerate(summary["worker_pids"]):
        rows = np.array([(s[1], s[3]) for s in samples if s[2] == pid and s[3] > 0], dtype=float)
        if rows.size == 0:
            continue
        w = summary["workers"][str(pid)]
        line, = ax.plot(rows[:, 0], rows[:, 1] / 2**20, label=f"worker {i + 1} (pid {pid}): "
                        f"{100 * w['growth_after_warmup']:+.1f} % after warm-up")
        base = w["rss_after_warmup_mb"]
        ax.axhspan(base, base * (1 + GROWTH_LIMIT), color=line.get_color(), alpha=0.08)
    ax.axvline(warmup, color="k", ls=":", label="end of warm-up")
    ax.set_xlabel("requests done")
    ax.set_ylabel("RSS, MiB")
    ax.set_ylim(bottom=0)
    ax.set_title(f"soak: {summary['requests_done']} requests, {summary['config']['workers']} workers, "
                 f"model {summary['model'].get('name')} (shaded: +10 % over the warm-up level)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the soak; exit code 1 if a worker grew too much, died, or an answer was wrong."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--requests", type=int, default=20_000)
    p.add_argument("--concurrency", type=int, default=4)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--warmup", type=float, default=0.1, help="fraction of the requests counted as warm-up")
    p.add_argument("--max-seconds", type=float, default=3600.0, help="stop after this long whatever the count")
    p.add_argument("--sample-every", type=float, default=1.0, help="seconds between RSS samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model", type=Path, default=None)
    p.add_argument("--tag", default="soak")
    args = p.parse_args(argv)
    if args.requests < 1 or args.concurrency < 1 or not 0 <= args.warmup < 1:
        p.error("--requests and --concurrency must be >= 1, 0 <= --warmup < 1")

    reqs = request_mix()
    before = machine_info()
    with Server(workers=args.workers, model_dir=args.model) as server:
        info = server.info()
        res = asyncio.run(_soak(server.base, server, reqs, args.requests, args.concurrency,
                                args.max_seconds, args.sample_every, args.seed))
    warmup = int(args.warmup * res["done"])
    workers = analyse(res["samples"], res["pids"], warmup)
    growths = [w.get("growth_after_warmup", float("inf")) for w in workers.values()]
    restarted = sorted(set(res["pids"]) ^ set(res["pids_after"]))
    summary: dict[str, Any] = {
        "tag": args.tag,
        "command": "python loadtests/soak.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(time.time() - res["elapsed_s"])),
        "config": {"requests": args.requests, "concurrency": args.concurrency, "workers": args.workers,
                   "warmup_requests": warmup, "sample_every_s": args.sample_every, "seed": args.seed},
        "model": {"name": info["model"]["name"], "version": info["model"]["version"]},
        "machine_before": before,
        "machine_after": machine_info(),
        "requests_done": res["done"],
        "elapsed_s": round(res["elapsed_s"], 1),
        "rps": round(res["done"] / res["elapsed_s"], 2),
        "unexpected_statuses": len(res["unexpected"]),
        "unexpected_examples": res["unexpected"][:10],
        "worker_pids": res["pids"],
        "workers_restarted": restarted,
        "workers": workers,
        "max_growth_after_warmup": round(max(growths), 4) if growths else None,
        "growth_limit": GROWTH_LIMIT,
        "latency_ms_by_kind": {k: {"n": len(v), **percentiles(v)} for k, v in sorted(res["latencies"].items())},
    }
    summary["flat"] = bool(growths) and max(growths) < GROWTH_LIMIT and not restarted
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"{args.tag}_samples.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("t_s", "requests_done", "pid", "rss_bytes"))
        w.writerows(res["samples"])
    write_json(RESULTS / f"{args.tag}_summary.json", summary)
    plot(summary, res["samples"], FIGURES / f"{args.tag}_rss.png")
    print(f"wrote loadtests/results/{args.tag}_summary.json, {args.tag}_samples.csv, docs/figures/{args.tag}_rss.png")
    for pid, wk in workers.items():
        print(f"  worker {pid}: {wk}")
    print(f"  requests {res['done']} in {res['elapsed_s']:.0f} s, unexpected statuses {len(res['unexpected'])}, "
          f"restarted {restarted}, flat: {summary['flat']}")
    ok = summary["flat"] and not res["unexpected"] and res["done"] > 0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
