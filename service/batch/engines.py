"""Where a batch runs: local worker processes (``--jobs N``) or a Dask cluster.

Both send each worker the :class:`~service.batch.job.BatchSpec` and chunks of paths; a
worker loads the backend once and answers file after file; the lines come back to this
process, which alone writes the results file (so it stays one file, resumable). The files
are read by the workers where they run: on a cluster every worker must see the same paths
(a shared or object-store file system mounted at the same place).

Dask distributed was chosen over Ray Data (and Spark) for the batch engine: on these
machines it was the fastest of the three in local mode (68 img/s against Ray 26, Spark 58
on 400 images, issue 13), it is pure-Python wheels with no daemon of its own to install,
its ``LocalCluster`` starts in a second or two (so the suite tests it), and the same code
runs against a scheduler on Kubernetes (``dask scheduler`` / ``dask worker`` pods, or the
Dask Kubernetes operator) by giving ``--scheduler tcp://HOST:8786``.
"""

from __future__ import annotations

import multiprocessing
from typing import Callable, Iterator

from .job import WORKER_LOST, BatchSpec, detect_file, detect_files, error_line

ENGINES = ("local", "dask")

Sink = Callable[[dict], None]


def chunks(paths: list[str], size: int) -> Iterator[list[str]]:
    for i in range(0, len(paths), size):
        yield paths[i:i + size]


# ------------------------------------------------------------------------------- local

_SPEC: BatchSpec | None = None


def _init_worker(spec: BatchSpec) -> None:
    global _SPEC
    import cv2

    cv2.setNumThreads(1)  # one process per core: no oversubscription
    _SPEC = spec


def _detect_in_worker(path: str) -> dict:
    assert _SPEC is not None
    return detect_file(_SPEC, path)


def run_local(spec: BatchSpec, paths: list[str], jobs: int, sink: Sink) -> None:
    """Answer ``paths`` on ``jobs`` processes (1 = in this process), each line to ``sink``."""
    if jobs == 1:
        _init_worker(spec)
        for p in paths:
            sink(detect_file(spec, p))
        return
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(jobs, initializer=_init_worker, initargs=(spec,)) as pool:
        for line in pool.imap_unordered(_detect_in_worker, paths, chunksize=8):
            sink(line)


# ------------------------------------------------------------------------------- dask

DASK_CHUNK = 16
"""Images per Dask task: big enough that the scheduler's ~1 ms per task is noise."""
DASK_TASKS_PER_WORKER = 4
"""Tasks in flight per worker thread: keeps every worker busy without submitting a whole
ten-million-image folder to the scheduler at once."""


def _dask_worker_setup(spec: BatchSpec, paths: list[str]) -> list[dict]:
    import cv2

    cv2.setNumThreads(1)
    return detect_files(spec, paths)


def run_dask(spec: BatchSpec, paths: list[str], jobs: int, sink: Sink, scheduler: str | None = None) -> dict:
    """Answer ``paths`` on Dask: a ``LocalCluster`` of ``jobs`` single-threaded worker
    processes on 127.0.0.1, or the cluster at ``scheduler``. Returns what it ran on."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ValueError("--engine dask needs the optional extra: pip install 'digital-eye[dask]'") from None
    import time

    t0 = time.perf_counter()
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="30s")
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    started_s = time.perf_counter() - t0
    try:
        threads = sum(client.nthreads().values()) or 1
        pending = chunks(paths, DASK_CHUNK)
        ac = as_completed()
        by_future = {}

        def submit() -> bool:
            chunk = next(pending, None)
            if chunk is None:
                return False
            fut = client.submit(_dask_worker_setup, spec, chunk, pure=False)
            by_future[fut.key] = chunk
            ac.add(fut)
            return True

        for _ in range(threads * DASK_TASKS_PER_WORKER):
            if not submit():
                break
        for fut in ac:
            chunk = by_future.pop(fut.key)
            try:
                lines = fut.result()
            except Exception as exc:  # the task was lost (workers died past Dask's retries)
                lines = [error_line(p, WORKER_LOST, f"the Dask task failed: {type(exc).__name__}: {exc}") for p in chunk]
            for line in lines:
                sink(line)
            fut.release()
            submit()
        return {"engine": "dask", "scheduler": scheduler or "LocalCluster", "threads": threads,
                "cluster_start_s": round(started_s, 2)}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
