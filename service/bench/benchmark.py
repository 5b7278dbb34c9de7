"""Bytes-to-answer benchmark: several detectors, foveated and full, side by side.

Every contender gets the same encoded image bytes (read into memory before timing) and is
timed from those bytes to its answer, decoding included, in one process, warm, with the
order of contenders rotated per image. Beside them the benchmark times the floor a full
scan cannot go below: decoding the image to grayscale at full resolution.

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

from ..eye.baseline import full_scan
from ..eye.detectors import Detector
from ..eye.grid import Grid, cell_distance
from ..eye.images import decode_gray, image_size
from ..eye.model import EyeModel
from ..eye.results import SearchOptions, SearchResult
from ..eye.search import search
from ..fit.dataset import LabelledImage
from ..fit.evaluate import accuracy, best_box_iou


@dataclass(frozen=True)
class Contender:
    """One way of answering: a method with a detector backend and its (per-image) model.

    Attributes
    ----------
    label : str
        e.g. ``"foveated cnn"``.
    method : {"mipomdp", "full"}
    model_for : callable
        ``model_for(i)`` is the model for item ``i`` (a fold's model in cross-validation).
    detector : Detector
    reduce : bool
        ``mipomdp`` only: decode at the plan's reduction (else at full resolution).
    """

    label: str
    method: str
    model_for: Callable[[int], EyeModel]
    detector: Detector
    reduce: bool = True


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


def answer_from_bytes(data: bytes, contender: Contender, model: EyeModel, options: SearchOptions) -> tuple[SearchResult, float, int]:
    """Run one contender on encoded bytes.

    Returns
    -------
    result : SearchResult
    decode_ms : float
        Time spent decoding (header included).
    reduction : int
        The JPEG reduction decoded at.
    """
    t0 = time.perf_counter()
    if contender.method == "full":
        image = decode_gray(data, 1)
        t1 = time.perf_counter()
        return full_scan(image.pixels, model, contender.detector, max_faces=options.max_faces), (t1 - t0) * 1000.0, 1
    if contender.method != "mipomdp":
        raise ValueError(f"unknown method {contender.method!r}")
    k = 1
    if contender.reduce and options.fallback == "none":
        w, h = image_size(data)
        k = model.plan(w, h, contender.detector.window).reduction
        image = decode_gray(data, k, (w, h))
    else:
        image = decode_gray(data, 1)
    t1 = time.perf_counter()
    return search(image, model, contender.detector, options), (t1 - t0) * 1000.0, k


def decode_floor_ms(data: bytes) -> float:
    """Time (ms) to decode the bytes to grayscale at full resolution, nothing else."""
    t0 = time.perf_counter()
    decode_gray(data, 1)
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
    for i in range(min(warmup, len(items))):
        data = items[i].path.read_bytes()
        decode_floor_ms(data)
        for c in contenders:
            answer_from_bytes(data, c, c.model_for(i), options)
    out: list[BytesOutcome] = []
    for i, it in enumerate(tqdm(items, desc="benchmark", unit="img", disable=not progress)):
        data = it.path.read_bytes()
        rot = i % len(runners)
        for r in runners[rot:] + runners[:rot]:
            if r is None:
                ms = decode_floor_ms(data)
                out.append(BytesOutcome(it.name, DECODE_LABEL, it.width, it.height, ms, ms, float("nan"), 0.0, False, 0, 1, it.size))
                continue
            model = r.model_for(i)
            t0 = time.perf_counter()
            res, dec_ms, k = answer_from_bytes(data, r, model, options)
            ms = (time.perf_counter() - t0) * 1000.0
            w, h = res.image_size
            truth = Grid(w, h, model.grid_size).cell_of(it.cx, it.cy)
            out.append(
                BytesOutcome(
                    file=it.name,
                    label=r.label,
                    width=w,
                    height=h,
                    ms=ms,
                    decode_ms=dec_ms,
                    grid_error=cell_distance(res.map_cell, truth),
                    iou=best_box_iou(res, it.box),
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
