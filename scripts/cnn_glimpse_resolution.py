"""How much of the CNN eye's extra grid error is its glimpse's resolution, and which
``min_face_px`` each fold's training images choose.

On GENKI-SZSL the CNN model's plan is a single glimpse: the whole image shrunk by
``f = min_face_px / 10`` (1.6 for the shipped 16 px). This runs the CNN over every image
shrunk by ``f`` (``INTER_AREA``, as the glimpse is rendered), maps its boxes back to
full-resolution pixels (as the eye does) and takes the full scan's rule (the cell with the
largest sum of box scores, :func:`~service.eye.baseline.full_scan`; no fitted table is
used), scored on the full-resolution grid. (Scored on the shrunk image's own grid instead,
the same boxes give about 0.07 cells less error at f = 1.6: the grid's integer cell edges
fall elsewhere, so errors on grids of different sizes do not compare.)
Then, for each fold, on the images that fold was fitted on (never its held-out ones), it
applies the rule written before the eye was refitted: the largest ``f`` whose mean error is
at most ``e(1.0) + 0.02``.

Example
-------
::

    OMP_NUM_THREADS=1 python scripts/cnn_glimpse_resolution.py --data ../shared/datasets/genki_szsl \\
        --model models/genki-cnn --json docs/results/cnn_glimpse_resolution.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from service.engine.native_threads import limit_native_threads
from service.eye.foveal_view import detect_scored
from service.eye.cnn import CNN_MIN_FACE
from service.eye.grid import Grid, cell_distance
from service.eye.model import EyeModel
from service.fit.dataset import load_dataset, read_gray
from service.fit.folds import fold_folder, held_out_names

SHRINKS = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6)
MARGIN = 0.02
"""The rule's tolerance: a shrink is acceptable while the scan's error is at most this above full resolution's."""


def errors_at_shrinks(items: list, model: EyeModel, shrinks: tuple[float, ...] = SHRINKS) -> dict[str, dict[float, float]]:
    """Per image name: the full CNN scan's grid error on the image shrunk by each ``f``."""
    detector = model.detector.build()
    out: dict[str, dict[float, float]] = {}
    for it in tqdm(items, desc="full scans", unit="img"):
        g0 = read_gray(it.path)
        h, w = g0.shape
        row = {}
        grid = Grid(w, h, model.grid_size)
        truth = grid.cell_of(it.cx, it.cy)
        for f in shrinks:
            g = g0 if f == 1.0 else cv2.resize(g0, (round(w / f), round(h / f)), interpolation=cv2.INTER_AREA)
            boxes, scores = detect_scored(detector, g)
            sx, sy = w / g.shape[1], h / g.shape[0]
            boxes = boxes.astype(float) * np.array([sx, sy, sx, sy])  # back to full-resolution pixels, as the eye maps them
            weight = grid.sum_per_cell(boxes, scores)
            r, c = divmod(int(np.argmax(weight)), grid.n)
            row[f] = cell_distance((c, r), truth)
        out[it.name] = row
    return out


def choose(errors: dict[str, dict[float, float]], names: list[str]) -> dict:
    """The curve over ``names`` and the rule's choice (the largest acceptable shrink)."""
    curve = {f: float(np.mean([errors[n][f] for n in names])) for f in SHRINKS}
    ok = [f for f in SHRINKS if curve[f] <= curve[1.0] + MARGIN]
    f = max(ok)
    return {"n_images": len(names), "curve": {str(k): round(v, 4) for k, v in curve.items()}, "chosen_shrink": f,
            "min_face_px": int(round(f * CNN_MIN_FACE))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--model", required=True, help="a CNN model folder with folds (only its geometry and folds are read)")
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    limit_native_threads(1)
    items = load_dataset(args.data)
    root = Path(args.model)
    errors = errors_at_shrinks(items, EyeModel.load(root))
    out = {"command": "python scripts/cnn_glimpse_resolution.py " + " ".join(sys.argv[1:] if argv is None else argv),
           "rule": f"per fold, on its training images: the largest shrink f with e(f) <= e(1.0) + {MARGIN}",
           "root (all images)": choose(errors, list(errors)), "folds": {}}
    for k in range(args.folds):
        held = held_out_names(EyeModel.load(fold_folder(root, k)))
        out["folds"][str(k)] = choose(errors, [n for n in errors if n not in held])
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
