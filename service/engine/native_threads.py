"""The native thread pools under the search: OpenMP's and BLAS's, at a fixed size.

OpenMP runtimes (the CNN backend's libgomp, loaded when its detector is built) and BLAS
(numpy's) start one thread per core by default. A worker already runs one search per
search thread (``DIGITAL_EYE_THREADS``, default: one per core), so each search's own pool
oversubscribes the cores, and libgomp's idle threads spin before they sleep. Measured
(docs/tracking.md, loadtests/README.md "OpenMP"): the CNN tracked 1.1 frames/s over the
WebSocket with the pools left alone and 12.6-16.5 with ``OMP_NUM_THREADS=1``; ``POST
/v1/detect?detector=cnn`` on 720p frames answered 2.7-3.4 requests/s to two clients left
alone, 4.0-4.7 at 1. OpenCV's own pool is not touched here: concurrent callers share it
(a busy pool runs a second caller's loop in that caller's thread), so it does not
oversubscribe, and it shortens one search.
"""

from __future__ import annotations

import os


def limit_native_threads(n: int) -> None:
    """Run OpenMP and BLAS with ``n`` threads in this process (``n <= 0``: leave them).

    ``OMP_NUM_THREADS`` covers OpenMP runtimes loaded later (an OpenMP runtime reads it
    once, when it loads); threadpoolctl resizes the ones already loaded.
    """
    if n <= 0:
        return
    from threadpoolctl import threadpool_limits

    os.environ["OMP_NUM_THREADS"] = str(n)
    threadpool_limits(n)
