"""A worker runs OpenMP and BLAS at ``native_threads`` per search thread (default 1): left at
one per core they oversubscribe the cores under concurrent searches (the CNN tracked 1.1
frames/s over the WebSocket, 12.6-16.5 pinned; loadtests/README.md, "OpenMP"). Checked in a
fresh interpreter, since the pools are process-wide."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

PROBE = textwrap.dedent(
    """
    import asyncio, json, os, sys

    import numpy as np  # its BLAS is loaded before the worker starts, as in uvicorn
    from threadpoolctl import threadpool_info

    from service.api.app import create_app
    from service.engine.backend import Backend
    from service.eye.model import untrained_model
    from tests.api.helpers import settings

    async def main(n):
        app = create_app(settings(native_threads=n), Backend(untrained_model()))
        async with app.router.lifespan_context(app):
            pools = [p["num_threads"] for p in threadpool_info()]
            print(json.dumps({"omp": os.environ.get("OMP_NUM_THREADS"), "pools": pools}))

    asyncio.run(main(int(sys.argv[1])))
    """
)


def _probe(n: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", PROBE, str(n)], capture_output=True, text=True,
                         timeout=120, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_worker_pins_openmp_and_blas_at_start_up():
    got = _probe(1)
    assert got["omp"] == "1"  # for libgomp, loaded later with the CNN detector
    assert got["pools"] and all(n == 1 for n in got["pools"])  # numpy's BLAS, already loaded


def test_zero_leaves_the_pools_alone():
    got = _probe(0)
    assert got["omp"] is None
