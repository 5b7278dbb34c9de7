"""Bytes-to-answer benchmark: several detectors, foveated and full, side by side.

Every contender gets the same encoded image bytes (read into memory before timing) and is
timed from those bytes to its answer, decoding included, in one process, warm, with the
order of contenders rotated per image. Each answers through the engine's front door
(:meth:`~service.engine.backend.Backend.answer`), so what is timed is what the service
runs. Beside them the benchmark times the floor a full scan cannot go below: decoding the
image to grayscale at full resolution with the same decoder.

- ``full``: decode at full resolution, run the detector over the whole image
  (:func:`~service.eye.baseline.full_scan`).
- ``mipomdp``: read the header, lay the fovea over the image size, decode at the plan's
  :attr:`~service.eye.fovea.FoveaPlan.reduction` (libjpeg DCT scaling), search.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
from tqdm import tqdm

from ..engine.backend import Backend, SearchRequest
from ..engine.decode import ImageLimits, decode_image
from ..eye.results import SearchOptions
from ..fit.dataset import LabelledImage
from ..fit.evaluate import accuracy, score


@dataclass(frozen=True)
class Contender:
    """One way of answering: a method with a detector backend and its (per-image) model.

    Attributes
    ----------
    label : str
        e.g. ``"foveated cnn"``.
    method : {"mipomdp", "full"}
    backend_for : callable
        ``backend_for(i)`` answers item ``i`` (a fold's model in cross-validation): the
        engine's front door, exactly what the service runs.
    """

    label: str
    method: str
    backend_for: Callable[[int], Backend]


@dataclass(frozen=True)
class BytesOutcome:
    """One contender on one image; times in ms from the bytes."""

    file: str
    label: str
    width: int
    height: int
    ms: float
    decode_ms: float
    grid_error: float
    iou: float
    face_found: bool
    fixations: int
    reduction: int
    face_size: float


def decode_floor_ms(data: bytes) -> float:
    """Time (ms) to decode the bytes to grayscale at full resolution with the service's
    decoder, nothing else."""
    t0 = time.perf_counter()
    decode_image(data, ImageLimits())
    return (time.perf_counter() - t0) * 1000.0


DECODE_LABEL = "decode only"


def benchmark_items(
    items: list[LabelledImage],
    contenders: list[Contender],
    options: SearchOptions,
    warmup: int = 2,
    progress: bool = True,
) -> list[BytesOutcome]:
    """Every contender (and the decode floor) on every image, from the bytes, rotated."""
    runners = [None, *contenders]  # None = the decode floor
    requests = {c.label: SearchRequest(c.method, options) for c in contenders}
    for i in range(min(warmup, len(items))):
        data = items[i].path.read_bytes()
        decode_floor_ms(data)
        for c in contenders:
            c.backend_for(i).answer(data, requests[c.label])
    out: list[BytesOutcome] = []
    for i, it in enumerate(tqdm(items, desc="benchmark", unit="img", disable=not progress)):
        data = it.path.read_bytes()
        rot = i % len(runners)
        for r in runners[rot:] + runners[:rot]:
            if r is None:
                ms = decode_floor_ms(data)
                out.append(BytesOutcome(it.name, DECODE_LABEL, it.width, it.height, ms, ms, float("nan"), 0.0, False, 0, 1, it.size))
                continue
            backend = r.backend_for(i)
            t0 = time.perf_counter()
            answer = backend.answer(data, requests[r.label])
            ms = (time.perf_counter() - t0) * 1000.0
            res, dec_ms, k = answer.result, answer.decode_ms, answer.image.reduction
            w, h = res.image_size
            error, overlap = score(res, it, backend.model.grid_size)
            out.append(
                BytesOutcome(
                    file=it.name,
                    label=r.label,
                    width=w,
                    height=h,
                    ms=ms,
                    decode_ms=dec_ms,
                    grid_error=error,
                    iou=overlap,
                    face_found=bool(res.faces),
                    fixations=res.n_fixations,
                    reduction=k,
                    face_size=it.size,
                )
            )
    return out


def summarize_bytes(outcomes: list[BytesOutcome]) -> dict:
    """Per contender: time (mean, median), grid error, hit rate, IoU >= 0.5 rate; plus each
    contender's median per-image time ratio to the decode floor and to every other."""
    labels = list(dict.fromkeys(o.label for o in outcomes))
    per = {lab: [o for o in outcomes if o.label == lab] for lab in labels}
    out: dict = {"n_images": len({o.file for o in outcomes}), "contenders": {}}
    for lab, rows in per.items():
        ms = np.array([o.ms for o in rows])
        d = {"n": len(rows), "mean_ms": float(ms.mean()), "median_ms": float(np.median(ms)),
             "mean_decode_ms": float(np.mean([o.decode_ms for o in rows]))}
        if lab != DECODE_LABEL:
            d.update({
                **accuracy(rows),
                "reductions": {str(k): int(v) for k, v in zip(*np.unique([o.reduction for o in rows], return_counts=True))},
            })
        out["contenders"][lab] = d
    by_file = {lab: {o.file: o.ms for o in rows} for lab, rows in per.items()}
    ratios: dict = {}
    for a in labels:
        for b in labels:
            if a == b:
                continue
            common = sorted(set(by_file[a]) & set(by_file[b]))
            if common:
                r = np.array([by_file[b][f] / by_file[a][f] for f in common])
                ratios[f"{b} / {a}"] = {"median_ratio": float(np.median(r)),
                                        "mean_ms_ratio": float(np.mean([by_file[b][f] for f in common]) / np.mean([by_file[a][f] for f in common]))}
    out["ratios"] = ratios
    return out


def outcome_rows(outcomes: list[BytesOutcome]) -> list[dict]:
    """The outcomes as JSON-ready dicts (the ``.images.json`` rows of ``benchmark --json``)."""
    return [asdict(o) for o in outcomes]
