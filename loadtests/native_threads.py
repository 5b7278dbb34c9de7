"""OpenMP and BLAS pools per search thread: ``POST /v1/detect?detector=cnn`` on a 1280 x 720
JPEG, with the worker's ``DIGITAL_EYE_NATIVE_THREADS`` at 1 (the default) and at 0 (the
libraries' own default, one thread per core).

For each setting, in alternating rounds, a fresh 1-worker server (two search threads, the
default on 2 cores) answers ``--requests`` sequential requests on one keep-alive
connection (median ms), then the same requests from two clients at once (requests/s).
The image is scikit-image's astronaut scaled to 1280 x 720. Needs the CNN backend
(``pip install '.[cnn]'``).

Example
-------
::

    python loadtests/native_threads.py --rounds 2 --requests 30

Writes ``loadtests/results/<tag>.json`` (``--tag`` defaults to ``native_threads``).
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, Server, check_loopback, machine_info, write_json  # noqa: E402
from overhead import StdlibClient  # noqa: E402

SIZE = (1280, 720)
"""(width, height) of the request's image."""
PATH = "/v1/detect?detector=cnn"


def frame_jpeg() -> bytes:
    """The astronaut scaled to :data:`SIZE`, as a JPEG."""
    from PIL import Image
    from skimage import data

    buf = io.BytesIO()
    Image.fromarray(data.astronaut()).resize(SIZE, Image.Resampling.BICUBIC).save(buf, "JPEG", quality=90)
    return buf.getvalue()


def measure(native_threads: int, jpeg: bytes, requests: int) -> dict[str, float]:
    """Sequential median ms and two-client requests/s on a fresh server."""
    env = {"DIGITAL_EYE_NATIVE_THREADS": str(native_threads), "DIGITAL_EYE_THREADS": "2"}
    with Server(workers=1, env=env) as server:
        base = check_loopback(server.base)
        client = StdlibClient(base)
        for _ in range(3):
            client.post(PATH, jpeg, "image/jpeg")
        ms = []
        for _ in range(requests):
            t = time.perf_counter()
            status, raw = client.post(PATH, jpeg, "image/jpeg")
            ms.append((time.perf_counter() - t) * 1000.0)
            if status != 200:
                raise RuntimeError(f"{status}: {raw[:200]!r}")
        client.close()

        def one(_: int) -> int:
            c = StdlibClient(base)
            try:
                return c.post(PATH, jpeg, "image/jpeg")[0]
            finally:
                c.close()

        t = time.perf_counter()
        with ThreadPoolExecutor(2) as pool:
            statuses = list(pool.map(one, range(requests)))
        rps = requests / (time.perf_counter() - t)
        if any(s != 200 for s in statuses):
            raise RuntimeError(f"statuses {sorted(set(statuses))}")
    return {"sequential_median_ms": round(statistics.median(ms), 2), "two_clients_rps": round(rps, 2)}


def main(argv: list[str] | None = None) -> int:
    """Alternate the two settings for ``--rounds`` rounds and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--requests", type=int, default=30)
    p.add_argument("--tag", default="native_threads")
    args = p.parse_args(argv)
    if args.rounds < 1 or args.requests < 1:
        p.error("--rounds and --requests must be >= 1")
    jpeg = frame_jpeg()
    before = machine_info()
    rounds = []
    for r in range(args.rounds):
        for n in (1, 0):
            got = measure(n, jpeg, args.requests)
            rounds.append({"round": r + 1, "native_threads": n, **got})
            print(f"  round {r + 1}, native_threads={n}: {got}", flush=True)
    summary = {
        "tag": args.tag,
        "command": "python loadtests/native_threads.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "image": {"source": "scikit-image astronaut, scaled to 1280x720", "bytes": len(jpeg)},
        "machine_before": before,
        "machine_after": machine_info(),
        "rounds": rounds,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_json(RESULTS / f"{args.tag}.json", summary)
    print(f"wrote loadtests/results/{args.tag}.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
