"""Concurrent requests give the answers of sequential ones (a detector per thread)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from .helpers import encode
from tests.serving import answer as _answer


def test_32_concurrent_requests_match_one_by_one(client, astronaut):
    # Four different images x two methods/policies, each asked four times at once.
    small = astronaut.resize((128, 128))  # the property does not depend on size: keep it quick
    images = [encode(small.rotate(angle), "PNG") for angle in (0, 90, 180, 270)]
    jobs = [
        (img, params)
        for img in images
        for params in ({"max_fixations": 5}, {"policy": "random", "seed": 11, "max_fixations": 5})
    ] * 4
    assert len(jobs) == 32

    def ask(job):
        img, params = job
        r = client.post("/v1/detect", params=params, content=img, headers={"content-type": "image/png"})
        assert r.status_code == 200, r.text
        return _answer(r.json())

    sequential = [ask(j) for j in jobs[:8]] * 4
    with ThreadPoolExecutor(max_workers=32) as pool:
        concurrent = list(pool.map(ask, jobs))
    assert concurrent == sequential


def test_detectors_are_per_thread_and_per_spec(real_backend):
    from service.engine.backend import DetectorPool

    pool = DetectorPool(real_backend.model.detector, capacity=2)
    with ThreadPoolExecutor(max_workers=2) as ex:
        a, b = ex.submit(pool.get).result(), ex.submit(lambda: pool.get()).result()
    main = pool.get()
    assert main is pool.get()  # one per thread, reused
    assert pool.get(1.2) is not main and pool.get(1.2).spec.scale_factor == 1.2
    for sf in (1.3, 1.4, 1.5):
        pool.get(sf)
    assert len(pool._variants) == 2  # bounded
    assert pool.get(None) is main
