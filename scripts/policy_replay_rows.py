"""Paired summary of two ``evaluate`` runs' per-image rows, leaving out a kernel's training images.

``digital-eye evaluate --json NAME.json`` writes ``NAME.images.json`` beside it (one row per
image and method). This compares the ``mipomdp`` rows of two runs on the images both
answered, without the images of the given recordings (those a replay kernel was trained
on), split by whether the image is in the fold that held them out::

    python scripts/policy_replay_rows.py --a ../cache/replay/ev-default-1000.images.json \
        --b ../cache/replay/ev-replay-1000.images.json --exclude ../cache/replay/fold0-train-600-part0.npz \
        --fold-model models/genki-haar/folds/fold-0 --json docs/results/policy_replay_7fold_1000.json

``--per-fold MODEL`` adds one summary per fold of MODEL (for runs where every fold has its
own kernel, trained on that fold's training images only).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.commandline import command_line  # noqa: E402
from service.fit.folds import held_out_names  # noqa: E402
from service.eye.model import EyeModel  # noqa: E402
from service.train.recorder import Recording  # noqa: E402

HIT = 1.5


def rows(path: str) -> dict[str, dict]:
    return {r["file"]: r for r in json.loads(Path(path).read_text()) if r["method"] == "mipomdp"}


def stats(a: dict, b: dict, names: list[str]) -> dict:
    ea = np.array([a[n]["grid_error"] for n in names])
    eb = np.array([b[n]["grid_error"] for n in names])
    fa = np.array([a[n]["fixations"] for n in names], float)
    fb = np.array([b[n]["fixations"] for n in names], float)
    ia = np.array([a[n]["iou"] >= 0.5 for n in names])
    ib = np.array([b[n]["iou"] >= 0.5 for n in names])
    ma = np.array([a[n]["ms"] for n in names])
    mb = np.array([b[n]["ms"] for n in names])
    d = eb - ea
    return {
        "n": len(names),
        "a": {"mean_grid_error": float(ea.mean()), "hit_rate": float((ea <= HIT).mean()), "mean_fixations": float(fa.mean()),
              "iou50_rate": float(ia.mean()), "mean_ms": float(ma.mean())},
        "b": {"mean_grid_error": float(eb.mean()), "hit_rate": float((eb <= HIT).mean()), "mean_fixations": float(fb.mean()),
              "iou50_rate": float(ib.mean()), "mean_ms": float(mb.mean())},
        "b_minus_a_grid_error": {"mean": float(d.mean()), "se": float(d.std(ddof=1) / np.sqrt(d.size))},
        "fixation_ratio_b_over_a": float(fb.mean() / fa.mean()),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--a", required=True, help="the reference run's .images.json")
    p.add_argument("--b", required=True, help="the other run's .images.json")
    p.add_argument("--exclude", nargs="*", default=[], help="recordings whose images are left out")
    p.add_argument("--fold-model", default=None, help="split the rest by this fold model's held_out list")
    p.add_argument("--per-fold", default=None, metavar="MODEL",
                   help="also summarise each fold of MODEL (MODEL/folds/fold-k's held_out list) on its own")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    a, b = rows(args.a), rows(args.b)
    excluded = {n for r in args.exclude for n in Recording.load(r).names}
    names = sorted((set(a) & set(b)) - excluded)
    out = {"command": command_line(program="python scripts/policy_replay_rows.py"),
           "excluded": len((set(a) & set(b)) & excluded), "all": stats(a, b, names)}
    if args.fold_model:
        held = held_out_names(EyeModel.load(args.fold_model))
        inside = [n for n in names if n in held]
        outside = [n for n in names if n not in held]
        out["in_fold"] = stats(a, b, inside)
        out["other_folds"] = stats(a, b, outside)
    if args.per_fold:
        out["folds"] = {}
        for folder in sorted((Path(args.per_fold) / "folds").glob("fold-*")):
            held = held_out_names(EyeModel.load(folder))
            out["folds"][folder.name] = stats(a, b, [n for n in names if n in held])
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
