"""Record the real looks of a fold's images for the replay environment (issue 10, item 3).

Runs the fold model's fovea and detector once per distinct patch of every chosen image
(:mod:`service.train.recorder`) and writes a recording ``.npz`` (outside the repo)::

    OMP_NUM_THREADS=1 nice -n 19 python scripts/record_looks.py --data ../shared/datasets/genki_szsl \
        --model models/genki-haar/folds/fold-0 --split train --n 400 --seed 0 --out ../cache/replay/fold0-train.npz

``--split train`` takes a seeded random ``--n`` of the images the fold model was fitted on,
``--split held-out`` of the images it held out (``--n 0``: all of them). A model without a
``held_out`` list (the root model, fitted on every image) has only training images.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.engine.backend import Backend  # noqa: E402
from service.eye.model import EyeModel  # noqa: E402
from service.fit.dataset import load_dataset  # noqa: E402
from service.fit.folds import held_out_names  # noqa: E402
from service.train.recorder import record_items  # noqa: E402


def choose(items: list, model: EyeModel, split: str, n: int, seed: int) -> list:
    """The fold's training (or held-out) images, a seeded ``n`` of them in dataset order."""
    held = held_out_names(model)
    if not held and split == "held-out":
        raise SystemExit("the model has no held_out list: pass a fold model (MODEL/folds/fold-k)")
    pool = [it for it in items if (it.name in held) == (split == "held-out")]
    if n and n < len(pool):
        keep = np.sort(np.random.default_rng(seed).permutation(len(pool))[:n])
        pool = [pool[i] for i in keep]
    return pool


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--model", required=True, help="a fold model folder (or the root model: --split train only)")
    p.add_argument("--split", choices=("train", "held-out"), required=True)
    p.add_argument("--n", type=int, default=0, help="how many images (0 = all of the split)")
    p.add_argument("--skip", type=int, default=0, help="leave out the first SKIP chosen images (record in parts)")
    p.add_argument("--count", type=int, default=0, help="then record at most COUNT of them (0 = the rest)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    model = EyeModel.load(args.model)
    items = choose(load_dataset(args.data), model, args.split, args.n, args.seed)[args.skip:]
    if args.count:
        items = items[: args.count]
    t0 = time.perf_counter()
    rec = record_items(items, Backend(model))
    seconds = time.perf_counter() - t0
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    rec.save(args.out)
    print(f"recorded {rec.n_images} images in {seconds:.0f} s ({seconds / max(rec.n_images, 1):.2f} s/img) -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
