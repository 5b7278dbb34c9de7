"""Diagnostics behind docs/large-images.md's explanations (not benchmarks).

    python scripts/cnn_diagnostics.py resolution --data ../shared/datasets/genki_szsl --every 7
        Mean grid distance from the label to the cell of the CNN's top box, with the image
        shrunk 1x, 1.2x, 1.6x (INTER_AREA): how the box centre moves with resolution.
    python scripts/cnn_diagnostics.py llr --model models/genki-cnn
        The fitted log-likelihood ratio of every symbol at a few offsets.
    python scripts/cnn_diagnostics.py profile --data ../shared/datasets/genki_szsl --model DIR --n 300
        Where a search's time goes on 180-px-wide GENKI images (cProfile), next to the full CNN.

Needs the ``.[cnn]`` extra; run with ``OMP_NUM_THREADS=1``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import cv2
import numpy as np

from service.eye.cnn import CnnSpec
from service.eye.grid import Grid, cell_distance
from service.eye.model import EyeModel
from service.eye.results import SearchOptions
from service.eye.search import search
from service.eye.symbols import describe
from service.fit.dataset import load_dataset, read_gray


def resolution(args: argparse.Namespace) -> None:
    det = CnnSpec(confidence=args.confidence).build()
    items = load_dataset(args.data)[:: args.every]
    shrinks = [float(s) for s in args.shrinks.split(",")]
    dist: dict[float, list[float]] = {f: [] for f in shrinks}
    for it in items:
        g = read_gray(it.path)
        h, w = g.shape
        grid = Grid(w, h, 21)
        truth = grid.cell_of(it.cx, it.cy)
        for f in shrinks:
            small = g if f == 1.0 else cv2.resize(g, (round(w / f), round(h / f)), interpolation=cv2.INTER_AREA)
            boxes, scores = det.detect_scored(small)
            if not len(boxes):
                dist[f].append(np.nan)
                continue
            i = int(np.argmax(scores))
            sx, sy = w / small.shape[1], h / small.shape[0]
            cx, cy = (boxes[i, 0] + boxes[i, 2] / 2) * sx, (boxes[i, 1] + boxes[i, 3] / 2) * sy
            dist[f].append(cell_distance(grid.cell_of(cx, cy), truth))
    print(f"{len(items)} images (every {args.every}th); top CNN box's cell vs the label")
    for f, d in dist.items():
        a = np.array(d)
        print(f"  shrink {f:>4}: mean distance {np.nanmean(a):.3f} cells, no box on {int(np.isnan(a).sum())}")


def llr(args: argparse.Namespace) -> None:
    m = EyeModel.load(args.model)
    names = describe(m.fovea.count_cap, m.fovea.confidence_bins)
    table = m.observation.log_ratio_table
    for dy, dx in [(0, 0), (0, 7), (8, 1)]:
        row = ", ".join(f"{n}: {v:+.2f}" for n, v in zip(names, table[dy, dx]))
        print(f"offset (|dy|, |dx|) = ({dy}, {dx}): {row}")


def profile(args: argparse.Namespace) -> None:
    cv2.setNumThreads(1)
    m = EyeModel.load(args.model)
    det = m.detector.build()
    items = [it for it in load_dataset(args.data) if it.width == 180][: args.n]
    imgs = [read_gray(it.path) for it in items]
    opt = SearchOptions(trace=False)
    for g in imgs[:5]:
        search(g, m, det, opt)
    t = time.perf_counter()
    for g in imgs:
        search(g, m, det, opt)
    t_search = (time.perf_counter() - t) / len(imgs) * 1000
    t = time.perf_counter()
    for g in imgs:
        det.detect_scored(g)
    t_full = (time.perf_counter() - t) / len(imgs) * 1000
    print(f"{len(imgs)} images 180 px wide: foveated search {t_search:.2f} ms, one CNN pass over the image {t_full:.2f} ms")
    pr = cProfile.Profile()
    pr.enable()
    for g in imgs:
        search(g, m, det, opt)
    pr.disable()
    pstats.Stats(pr).sort_stats("cumtime").print_stats(12)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("resolution")
    r.add_argument("--data", required=True)
    r.add_argument("--every", type=int, default=7)
    r.add_argument("--shrinks", default="1,1.2,1.6")
    r.add_argument("--confidence", type=float, default=0.2)
    r.set_defaults(func=resolution)
    q = sub.add_parser("llr")
    q.add_argument("--model", required=True)
    q.set_defaults(func=llr)
    s = sub.add_parser("profile")
    s.add_argument("--data", required=True)
    s.add_argument("--model", required=True)
    s.add_argument("--n", type=int, default=300)
    s.set_defaults(func=profile)
    args = p.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
