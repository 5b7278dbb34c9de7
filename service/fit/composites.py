"""Images with two faces, for measuring the probability of every face a search reports.

GENKI-SZSL has one labelled face per image, so the evaluation's ECE covers the most
probable face only. With ``max_faces`` > 1 the later faces' probabilities come from
searches after the earlier faces' cells were ruled out, which the single-face images cannot
test. Here two held-out images of one fold are put side by side (the taller one shrunk to
the other's height, ``INTER_AREA``): a labelled image with two faces from the same photo
collection. Each composite is searched with ``max_faces=2`` together with the first of its
two images alone (one face: any second face there is a stray), so that a second face is
there in half of the searches.

A reported face is a hit when it lies within :data:`~service.fit.evaluate.HIT_RADIUS` cells
of a labelled face no more probable reported face has claimed (greedy, most probable first).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Hashable

import cv2
import numpy as np
from tqdm import tqdm

from ..engine.backend import Backend, SearchRequest
from ..eye.grid import Grid, cell_distance
from ..eye.results import Face, SearchOptions, SearchResult
from .dataset import LabelledImage, read_gray
from .evaluate import HIT_RADIUS
from .reliability import reliability

LATER_FACES = 2
"""``max_faces`` of the searches: the most probable face and one more."""


@dataclass(frozen=True)
class LabelledFrame:
    """A grayscale image and its labelled face centres (pixels)."""

    gray: np.ndarray
    centers: tuple[tuple[float, float], ...]


def side_by_side(a: LabelledImage, b: LabelledImage) -> LabelledFrame:
    """``a`` and ``b`` side by side at the smaller one's height, with both faces.

    Returns
    -------
    LabelledFrame
        ``gray`` is ``(h, w_a' + w_b')`` with ``h = min(h_a, h_b)``.
    """
    return _joined(read_gray(a.path), a, read_gray(b.path), b)


def two_face_frames(a: LabelledImage, b: LabelledImage) -> tuple[LabelledFrame, LabelledFrame]:
    """The composite of ``a`` and ``b`` (:func:`side_by_side`) and ``a`` alone, each image read once."""
    ga, gb = read_gray(a.path), read_gray(b.path)
    return _joined(ga, a, gb, b), LabelledFrame(ga, ((a.cx, a.cy),))


def _joined(ga: np.ndarray, a: LabelledImage, gb: np.ndarray, b: LabelledImage) -> LabelledFrame:
    h = min(ga.shape[0], gb.shape[0])
    parts, centers, x0 = [], [], 0
    for g, it in ((ga, a), (gb, b)):
        s = h / g.shape[0]
        if s != 1.0:
            g = cv2.resize(g, (max(1, round(g.shape[1] * s)), h), interpolation=cv2.INTER_AREA)
        parts.append(g)
        centers.append((x0 + it.cx * s, it.cy * s))
        x0 += g.shape[1]
    return LabelledFrame(np.ascontiguousarray(np.hstack(parts)), tuple(centers))


def face_hits(result: SearchResult, centers: tuple[tuple[float, float], ...], grid_size: int,
              order: str = "probability") -> list[tuple[Face, bool]]:
    """Each reported face and whether it is a hit, most probable first (``order="round"``:
    in the order the search found them); each labelled face can make one hit."""
    w, h = result.image_size
    grid = Grid(w, h, grid_size)
    free = [grid.cell_of(*c) for c in centers]
    key = (lambda f: -f.probability) if order == "probability" else (lambda f: f.round)
    out = []
    for face in sorted(result.faces, key=key):
        d = [cell_distance(face.cell, c) for c in free]
        hit = bool(d) and min(d) <= HIT_RADIUS
        if hit:
            free.pop(int(np.argmin(d)))
        out.append((face, hit))
    return out


def later_face_pairs(backend: Backend, sample: list[LabelledImage], request: SearchRequest,
                     progress: bool = True) -> list[tuple[float, bool]]:
    """``(raw probability, hit)`` of the second face (round 2) of searches with
    ``max_faces=2`` on composites of consecutive images of ``sample`` and on the first of
    each alone (a second face there is never a hit). The backend's model should report
    every second face (a later calibration that passes everything) so that the pairs cover
    every raw probability; a round-2 face is a hit when it lies at the labelled face the
    first face did not claim."""
    request = SearchRequest(options=dataclasses.replace(request.options, max_faces=LATER_FACES, trace=False))
    out = []
    for a, b in tqdm(list(zip(sample[0::2], sample[1::2])), desc="two-face calibration searches", unit="pair",
                     disable=not progress):
        for frame in two_face_frames(a, b):
            res = backend.answer(frame.gray, request).result
            out += [(f.raw_probability, hit) for f, hit in face_hits(res, frame.centers, backend.model.grid_size, "round")
                    if f.round == 2]
    return out


def same_fold_pairs(n_items: int, fold_of: Callable[[int], Hashable], limit: int) -> list[tuple[int, int]]:
    """Up to ``limit`` disjoint pairs of item indices held out by the same fold (the same
    ``fold_of(i)``), in order."""
    waiting: dict[Hashable, int] = {}
    pairs = []
    for i in range(n_items):
        f = fold_of(i)
        if f in waiting:
            pairs.append((waiting.pop(f), i))
            if len(pairs) >= limit:
                break
        else:
            waiting[f] = i
    return pairs


def every_face_calibration(
    items: list[LabelledImage],
    backend_for: Callable[[int], Backend],
    options: SearchOptions,
    n: int,
    progress: bool = True,
) -> dict:
    """The reliability of every face the eye reports with ``max_faces=2``, on ``n``
    composites of two held-out images and the first image of each alone (see the module
    docstring), each searched by the fold model that held them out (``backend_for(i)``:
    two images pair only when the same backend answers both).

    Returns
    -------
    dict
        ``n_composites``, ``ece`` and ``reliability`` over all reported faces, and per rank
        (``"1"``: the most probable face of a search, ``"2"``: the other) the faces, their
        mean probability, hit rate and ECE; ``both_found_rate`` (composites with both faces
        hit) and ``stray_second_face_rate`` (single images with a second face reported).
    """
    request = SearchRequest(options=dataclasses.replace(options, max_faces=LATER_FACES, trace=False))
    rows: list[tuple[int, float, bool]] = []  # (rank, probability, hit)
    both = strays = 0
    pairs = same_fold_pairs(len(items), backend_for, n)
    for i, j in tqdm(pairs, desc="two-face composites", unit="pair", disable=not progress):
        backend = backend_for(i)
        for frame, is_pair in zip(two_face_frames(items[i], items[j]), (True, False)):
            res = backend.answer(frame.gray, request).result
            hits = face_hits(res, frame.centers, backend.model.grid_size)
            rows += [(rank, f.probability, hit) for rank, (f, hit) in enumerate(hits, 1)]
            if is_pair:
                both += sum(h for _, h in hits) == 2
            else:
                strays += len(hits) >= 2
    out: dict = {"n_composites": len(pairs), "max_faces": LATER_FACES}
    ece, points = reliability(np.array([p for _, p, _ in rows]), np.array([h for _, _, h in rows], bool))
    out.update({"n_faces": len(rows), "ece": ece, "reliability": points, "by_rank": {}})
    for rank in (1, 2):
        sel = [(p, h) for r, p, h in rows if r == rank]
        if sel:
            p, h = np.array([s[0] for s in sel]), np.array([s[1] for s in sel], bool)
            out["by_rank"][str(rank)] = {"n_faces": len(sel), "mean_probability": float(p.mean()),
                                         "hit_rate": float(h.mean()), "ece": reliability(p, h)[0]}
    out["both_found_rate"] = both / len(pairs) if pairs else None
    out["stray_second_face_rate"] = strays / len(pairs) if pairs else None
    return out
