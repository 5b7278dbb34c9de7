"""Side-by-side evaluation of MI-POMDP and the full-image baseline (Section V-F, Table II).

Both methods answer the same image bytes through the engine's front door
(:class:`~service.engine.backend.Backend`, as the service does) in one process, warm,
interleaved (the order alternates per image so neither always runs with a hotter cache).
Times are wall-clock around the search and include everything the engine does after
decoding: cropping, resizing, detection, inference and control.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Callable, Iterator

import numpy as np
from tqdm import tqdm

from ..engine.backend import Backend, SearchRequest
from ..engine.decode import DecodedImage
from ..eye.calibration import PLACE_RADIUS
from ..eye.grid import Grid, Rect, cell_distance
from ..eye.results import METHODS, SearchOptions, SearchResult
from .dataset import LabelledImage, read_gray
from .reliability import reliability

HIT_RADIUS = PLACE_RADIUS
"""A result within this many grid cells of the labelled cell is a hit: the radius of the
place a face's probability is about."""
IOU_MATCH = 0.5
"""A reported box with at least this IoU with the labelled box matches it (``iou50_rate``)."""
FACE_FREE_MIN_SIDE = 48
"""Smallest side (px) of a face-free crop (:func:`face_free_crop`)."""


@dataclass(frozen=True)
class Outcome:
    """One method on one image."""

    file: str
    method: str
    width: int
    height: int
    ms: float
    grid_error: float
    fixations: int
    iou: float
    face_found: bool
    face_size: float = 0.0
    fallback: bool = False
    probability: float = float("nan")
    """The reported (most probable) face's probability; NaN when no face was reported."""
    face_hit: bool = False
    """Whether that face is within :data:`HIT_RADIUS` cells of the labelled face."""


def iou(a: Rect, b: Rect) -> float:
    """Intersection over union of two boxes."""
    ix = max(0, min(a.x + a.w, b.x + b.w) - max(a.x, b.x))
    iy = max(0, min(a.y + a.h, b.y + b.h) - max(a.y, b.y))
    inter = ix * iy
    union = a.area + b.area - inter
    return inter / union if union > 0 else 0.0


def best_box_iou(result: SearchResult, truth: Rect) -> float:
    """The best IoU of any reported face box with the labelled box (0 without a face)."""
    return max((iou(f.box, truth) for f in result.faces), default=0.0)


def score(result: SearchResult, item: LabelledImage, grid_size: int) -> tuple[float, float]:
    """``(grid error, IoU)`` of a result against its label: the distance in cells from the
    result's MAP cell to the labelled face's cell, and the best box's IoU with the label."""
    w, h = result.image_size
    truth = Grid(w, h, grid_size).cell_of(item.cx, item.cy)
    return cell_distance(result.map_cell, truth), best_box_iou(result, item.box)


def reported_face(result: SearchResult, item: LabelledImage, grid_size: int) -> tuple[float, bool]:
    """``(probability, hit)`` of the most probable reported face (``(nan, False)`` without
    one): its probability and whether it lies within :data:`HIT_RADIUS` cells of the label."""
    if not result.faces:
        return float("nan"), False
    face = max(result.faces, key=lambda f: f.probability)
    w, h = result.image_size
    truth = Grid(w, h, grid_size).cell_of(item.cx, item.cy)
    return face.probability, cell_distance(face.cell, truth) <= HIT_RADIUS


def run_method(backend: Backend, image: DecodedImage, request: SearchRequest) -> tuple[SearchResult, float]:
    """Answer one decoded image through the front door and time the search (ms, wall clock)."""
    t0 = time.perf_counter()
    res = backend.search(image, request)
    return res, (time.perf_counter() - t0) * 1000.0


def _requests(options: SearchOptions, methods: tuple[str, ...], scale_factor: float | None) -> dict[str, SearchRequest]:
    return {m: SearchRequest(m, options, scale_factor) for m in methods}


def evaluate_items(
    items: list[LabelledImage],
    backend_for: Callable[[int], Backend],
    options: SearchOptions,
    methods: tuple[str, ...] = METHODS,
    scale_factor: float | None = None,
    warmup: int = 3,
    progress: bool = True,
    desc: str = "evaluate",
) -> list[Outcome]:
    """Run every method on every image, interleaved.

    Each image's bytes are decoded as the service decodes them for each method
    (:meth:`~service.engine.backend.Backend.decode`, untimed); the search is timed.

    Parameters
    ----------
    items : list of LabelledImage
    backend_for : callable
        ``backend_for(i)`` answers ``items[i]`` (a fold's model in cross-validation).
    options : SearchOptions
    scale_factor : float, optional
        Another pyramid step than the models' (the cascade).
    warmup : int
        Untimed runs on the first image(s) before measuring.
    """
    requests = _requests(options, methods, scale_factor)
    out: list[Outcome] = []
    for i in range(min(warmup, len(items))):
        data = items[i].path.read_bytes()
        for req in requests.values():
            backend_for(i).answer(data, req)
    for i, it in enumerate(tqdm(items, desc=desc, unit="img", disable=not progress)):
        data = it.path.read_bytes()
        backend = backend_for(i)
        order = methods if i % 2 == 0 else tuple(reversed(methods))
        image: DecodedImage | None = None
        for m in order:
            if image is None or image.reduction != backend.reduction(image.width, image.height, requests[m]):
                image = backend.decode(data, requests[m])  # methods that decode alike share one decode
            res, ms = run_method(backend, image, requests[m])
            error, overlap = score(res, it, backend.model.grid_size)
            prob, hit = reported_face(res, it, backend.model.grid_size)
            out.append(
                Outcome(
                    file=it.name,
                    method=m,
                    width=image.width,
                    height=image.height,
                    ms=ms,
                    grid_error=error,
                    fixations=res.n_fixations,
                    iou=overlap,
                    face_found=bool(res.faces),
                    face_size=it.size,
                    fallback=res.fallback,
                    probability=prob,
                    face_hit=hit,
                )
            )
    return out


def face_free_crop(gray: np.ndarray, face: Rect, min_side: int = FACE_FREE_MIN_SIDE) -> np.ndarray | None:
    """The largest strip of the image beside the labelled face box (with a margin of half
    the face size), or ``None`` if none is at least ``min_side`` on both sides.

    Other, unlabelled faces may still be in it; the false-positive rate measured on such
    crops is therefore an upper bound.
    """
    h, w = gray.shape
    m = face.w // 2
    x0, x1 = max(0, face.x - m), min(w, face.x + face.w + m)
    y0, y1 = max(0, face.y - m), min(h, face.y + face.h + m)
    candidates = [
        (0, 0, x0, h),  # left
        (x1, 0, w - x1, h),  # right
        (0, 0, w, y0),  # top
        (0, y1, w, h - y1),  # bottom
    ]
    x, y, cw, ch = max(candidates, key=lambda r: r[2] * r[3] if min(r[2], r[3]) >= min_side else -1)
    if min(cw, ch) < min_side:
        return None
    return np.ascontiguousarray(gray[y : y + ch, x : x + cw])


def searchable_crop(item: LabelledImage, grid_size: int) -> np.ndarray | None:
    """The face-free crop of ``item``'s image (:func:`face_free_crop`), or ``None`` when it
    has none or one smaller than the grid (a search needs a pixel per cell)."""
    crop = face_free_crop(read_gray(item.path), item.box)
    return None if crop is None or min(crop.shape) < grid_size else crop


def held_out_crops(items: list[LabelledImage], fold_of: dict[str, int], grid_size: int,
                   progress: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """``(fold, crop)``: the searchable crop of every item a fold held out, with that fold;
    items in no fold or without such a crop are left out."""
    for it in tqdm(items, desc="face-free crops", unit="crop", disable=not progress):
        if it.name not in fold_of:
            continue
        crop = searchable_crop(it, grid_size)
        if crop is not None:
            yield fold_of[it.name], crop


def false_positive_rates(
    items: list[LabelledImage],
    backend_for: Callable[[int], Backend],
    options: SearchOptions,
    methods: tuple[str, ...] = METHODS,
    scale_factor: float | None = None,
    progress: bool = True,
) -> dict[str, dict]:
    """Share of face-free crops on which each method reports a face."""
    requests = _requests(options, methods, scale_factor)
    found = {m: 0 for m in methods}
    n = 0
    for i, it in enumerate(tqdm(items, desc="face-free crops", unit="img", disable=not progress)):
        backend = backend_for(i)
        crop = searchable_crop(it, backend.model.grid_size)
        if crop is None:
            continue
        n += 1
        for m in methods:
            found[m] += bool(backend.answer(crop, requests[m]).result.faces)
    return {m: {"n_crops": n, "false_positive_rate": (found[m] / n) if n else None} for m in methods}


FACE_SIZE_BINS = (0.0, 0.1, 0.2, 0.3, 0.4, float("inf"))
"""Face side as a fraction of the image's major axis: the GENKI-SZSL bins (Section V-C)."""


def by_face_size(outcomes: list[Outcome], method: str) -> list[dict]:
    """Mean grid error, hit rate and time per face-size bin."""
    rows = [o for o in outcomes if o.method == method]
    rel = np.array([o.face_size / max(o.width, o.height) for o in rows])
    out = []
    for lo, hi in zip(FACE_SIZE_BINS[:-1], FACE_SIZE_BINS[1:]):
        sel = [o for o, r in zip(rows, rel) if lo <= r < hi]
        if not sel:
            continue
        err = np.array([o.grid_error for o in sel])
        out.append({
            "bin": [lo, hi if np.isfinite(hi) else None],
            "n": len(sel),
            "mean_grid_error": float(err.mean()),
            "hit_rate": float((err <= HIT_RADIUS).mean()),
            "mean_ms": float(np.mean([o.ms for o in sel])),
            "mean_fixations": float(np.mean([o.fixations for o in sel])),
        })
    return out


def summarize(outcomes: list[Outcome], method: str) -> dict:
    """Table II row plus extras for one method."""
    rows = [o for o in outcomes if o.method == method]
    if not rows:
        return {}
    ms = np.array([o.ms for o in rows])
    px = np.array([o.width * o.height for o in rows], float)
    return {
        "n": len(rows),
        "mean_ms": float(ms.mean()),
        "median_ms": float(np.median(ms)),
        "ms_per_kpx": float(ms.sum() / (px.sum() / 1000.0)),
        **accuracy(rows),
        "fallback_rate": float(np.mean([o.fallback for o in rows])),
        **_calibration(rows),
    }


def _calibration(rows: list[Outcome]) -> dict:
    """``ece`` and the reliability diagram's points over the reported faces (see
    :mod:`.reliability`); for the full scan the "probability" is its share of box scores."""
    faces = [o for o in rows if o.face_found]
    ece, points = reliability(np.array([o.probability for o in faces]), np.array([o.face_hit for o in faces]))
    return {"ece": ece, "reliability": points}


def accuracy(rows: list) -> dict:
    """Grid error (mean, median), hit rate, fixations, IoU >= 0.5 and face-found rates of
    outcome rows (anything with ``grid_error``, ``iou``, ``face_found``, ``fixations``)."""
    err = np.array([o.grid_error for o in rows])
    return {
        "mean_grid_error": float(err.mean()),
        "median_grid_error": float(np.median(err)),
        "hit_rate": float((err <= HIT_RADIUS).mean()),
        "mean_fixations": float(np.mean([o.fixations for o in rows])),
        "iou50_rate": float(np.mean([o.iou >= IOU_MATCH for o in rows])),
        "face_found_rate": float(np.mean([o.face_found for o in rows])),
    }


def report(outcomes: list[Outcome], methods: tuple[str, ...] = METHODS) -> dict:
    """``{"n_images", "methods": {m: summary}, "speedup", "median_speedup"}``."""
    summ = {m: summarize(outcomes, m) for m in methods}
    out: dict = {"n_images": len({o.file for o in outcomes}), "methods": summ,
                 "by_face_size": {m: by_face_size(outcomes, m) for m in methods}}
    if "mipomdp" in summ and "full" in summ and summ["mipomdp"] and summ["full"]:
        out["speedup"] = summ["full"]["mean_ms"] / summ["mipomdp"]["mean_ms"]
        a = np.array([o.ms for o in outcomes if o.method == "full"])
        b = np.array([o.ms for o in outcomes if o.method == "mipomdp"])
        out["median_speedup"] = float(np.median(a / b))
    return out


def outcomes_to_rows(outcomes: list[Outcome]) -> list[dict]:
    """The outcomes as JSON-ready dicts (the ``.images.json`` rows of ``evaluate --json``)."""
    return [asdict(o) for o in outcomes]
