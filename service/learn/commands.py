"""``digital-eye fit`` and ``digital-eye evaluate``: thin command-line clients of the engine."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from ..eye.detectors import DetectorSpec
from ..eye.fovea import FoveaOptions
from ..eye.model import EyeModel, default_model_dir
from ..eye.results import POLICIES, SearchOptions
from .dataset import DatasetError, LabelledImage, load_dataset
from .evaluate import evaluate_items, false_positive_rates, outcomes_to_rows, report
from .fit import EyeGeometry, fit


def _command_line() -> str:
    return "digital-eye " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def add_search_arguments(p: argparse.ArgumentParser) -> None:
    """Search options shared by ``evaluate`` and ``detect``."""
    p.add_argument("--policy", choices=POLICIES, default="kernel", help="fixation policy (default: kernel)")
    p.add_argument("--confidence", type=float, default=None, help="stop when the top posterior reaches this")
    p.add_argument("--max-fixations", type=int, default=SearchOptions.max_fixations)
    p.add_argument("--no-repeat-stop", action="store_true", help="do not stop at the first repeated fixation")
    p.add_argument("--inhibit-return", action="store_true", help="never fixate a cell twice (pick the best unvisited cell)")
    p.add_argument("--deadline-ms", type=float, default=None)
    p.add_argument("--max-faces", type=int, default=1)
    p.add_argument("--sample", action="store_true", help="sample fixations from the softmax policy")


def search_options(args: argparse.Namespace, seed: int | None = None) -> SearchOptions:
    return SearchOptions(
        policy=args.policy,
        sample=args.sample,
        stop_on_repeat=not args.no_repeat_stop,
        inhibit_return=args.inhibit_return,
        confidence=args.confidence,
        max_fixations=args.max_fixations,
        deadline_ms=args.deadline_ms,
        max_faces=args.max_faces,
        seed=seed,
        trace=False,
    )


def cmd_fit(args: argparse.Namespace) -> int:
    items = load_dataset(args.data)
    # images are fitted in a seeded random order, so that an interrupted fit (resumed
    # from --stats) and a --limit N fit both hold a random sample of the dataset
    order = np.random.default_rng(args.fold_seed).permutation(len(items))
    items = [items[i] for i in order[: args.limit]]
    geometry = EyeGeometry(
        fovea=FoveaOptions(restrict_sizes=args.restrict_sizes),
        detector=DetectorSpec(scale_factor=args.scale_factor),
    )
    out = Path(args.out)
    report_ = fit(
        items,
        out,
        geometry,
        dataset=str(Path(args.data).name),
        command=_command_line(),
        folds=args.folds,
        fold_seed=args.fold_seed,
        jobs=args.jobs,
        stats_path=Path(args.stats) if args.stats else None,
    )
    print(f"fitted {report_.n_images} images in {report_.seconds:.0f} s -> {out} (+{len(report_.fold_dirs)} folds)")
    return 0


def _fold_models(model_dir: Path, items: list[LabelledImage], folds: int) -> tuple[list[EyeModel], dict[str, int]]:
    """Load ``model_dir/folds/fold-i`` and map every item to the fold that held it out."""
    models = []
    fold_of: dict[str, int] = {}
    for f in range(folds):
        fdir = model_dir / "folds" / f"fold-{f}"
        m = EyeModel.load(fdir)
        models.append(m)
        for name in m.provenance.get("held_out", []):
            fold_of[name] = f
    if not any(it.name in fold_of for it in items):
        raise DatasetError(
            f"no image of this dataset is in a fold of {model_dir}; "
            "fit the folds on this dataset first (digital-eye fit --folds 7)"
        )
    return models, fold_of


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.threads is not None:
        cv2.setNumThreads(args.threads)
        os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    items = load_dataset(args.data)
    rng = np.random.default_rng(args.seed)
    if args.limit is not None and args.limit < len(items):
        keep = np.sort(rng.permutation(len(items))[: args.limit])
        items = [items[i] for i in keep]
    model_dir = Path(args.model) if args.model else default_model_dir()
    if args.folds:
        models, fold_of = _fold_models(model_dir, items, args.folds)
        outside = [it for it in items if it.name not in fold_of]
        if outside:
            print(f"note: {len(outside)} images were not in the fitted folds (a subset fit); evaluating the other {len(items) - len(outside)}")
            items = [it for it in items if it.name in fold_of]
        fold_idx = [fold_of[it.name] for it in items]
        model_for = lambda i: models[fold_idx[i]]  # noqa: E731
        base = models[0]
    else:
        base = EyeModel.load(model_dir)
        model_for = lambda i: base  # noqa: E731
    spec = base.detector
    if args.scale_factor is not None:
        spec = DetectorSpec(**{**spec.__dict__, "scale_factor": args.scale_factor})
    detector = spec.build()
    options = search_options(args, seed=args.seed)
    t0 = time.perf_counter()
    outcomes = evaluate_items(items, model_for, detector, options)
    result = report(outcomes)
    result.update(
        {
            "command": _command_line(),
            "dataset": str(args.data),
            "model": str(model_dir),
            "folds": args.folds,
            "options": {k: v for k, v in options.__dict__.items()},
            "detector": spec.describe(),
            "threads": args.threads,
            "opencv": cv2.__version__,
            "seconds": round(time.perf_counter() - t0, 1),
        }
    )
    if args.face_free:
        sub = items[: args.face_free]
        result["face_free"] = false_positive_rates(sub, model_for, detector, options)
    _print_table(result)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        per_image = Path(args.json).with_suffix(".images.json")
        per_image.write_text(json.dumps(outcomes_to_rows(outcomes)) + "\n")
        print(f"wrote {args.json} and {per_image}")
    if args.plots:
        from .plots import fig14_time_vs_size

        path = fig14_time_vs_size(outcomes, Path(args.plots))
        print(f"wrote {path}")
    return 0


def _print_table(result: dict) -> None:
    ms = result["methods"]
    rows = [
        ("Mean runtime (ms)", "mean_ms", "{:.1f}"),
        ("Median runtime (ms)", "median_ms", "{:.1f}"),
        ("Scaling (ms/1000px)", "ms_per_kpx", "{:.3f}"),
        ("Error (grid cells)", "mean_grid_error", "{:.2f}"),
        ("Hit rate (<=1.5 cells)", "hit_rate", "{:.3f}"),
        ("Box IoU>=0.5 rate", "iou50_rate", "{:.3f}"),
        ("Mean fixations", "mean_fixations", "{:.2f}"),
    ]
    print(f"{'Measure':<26}{'MI-POMDP':>12}{'Full image':>12}")
    for label, key, fmt in rows:
        a = fmt.format(ms["mipomdp"][key]) if ms.get("mipomdp") else "-"
        b = fmt.format(ms["full"][key]) if ms.get("full") else "-"
        print(f"{label:<26}{a:>12}{b:>12}")
    if "face_free" in result:
        ff = result["face_free"]
        print(f"{'False positives (crops)':<26}{ff['mipomdp']['false_positive_rate']:>12.3f}{ff['full']['false_positive_rate']:>12.3f}")
    if "speedup" in result:
        print(f"speedup (mean ms ratio): {result['speedup']:.2f}x; median per-image ratio: {result['median_speedup']:.2f}x; images: {result['n_images']}")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``fit`` and ``evaluate``."""
    p = sub.add_parser("fit", help="fit the multinomial observation model on a dataset (Section V-C)")
    p.add_argument("--data", required=True, help="dataset folder (images/ + labels.csv)")
    p.add_argument("--out", required=True, help="model folder to write, e.g. models/genki-haar")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--folds", type=int, default=7, help="also write this many hold-out fold models (0: none)")
    p.add_argument("--fold-seed", type=int, default=0)
    p.add_argument("--limit", type=int, default=None, help="use a seeded random subset of N images")
    p.add_argument("--scale-factor", type=float, default=DetectorSpec.scale_factor)
    p.add_argument("--restrict-sizes", action="store_true", help="limit each patch to the face sizes it is responsible for")
    p.add_argument("--stats", default=None, help="cache the per-image statistics here (.npz)")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("evaluate", help="MI-POMDP vs the full-image baseline, side by side (Table II)")
    p.add_argument("--data", required=True)
    p.add_argument("--model", default=None, help="model folder (default: the embedded model)")
    p.add_argument("--folds", type=int, default=0, help="cross-validate with the model's hold-out folds")
    p.add_argument("--limit", type=int, default=None, help="a seeded random subset of N images")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1: single-threaded)")
    p.add_argument("--json", default=None, help="write the summary here (+ per-image rows beside it)")
    p.add_argument("--plots", default=None, help="write figures (Fig. 14) into this folder")
    p.add_argument("--scale-factor", type=float, default=None, help="override the detector's scaleFactor")
    p.add_argument("--face-free", type=int, default=0, help="also measure false positives on N face-free crops")
    add_search_arguments(p)
    p.set_defaults(func=cmd_evaluate)
