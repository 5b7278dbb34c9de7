"""``digital-eye fit``, ``evaluate``, ``sweep`` and ``calibrate``: thin command-line clients of
:mod:`.fitting`, :mod:`.evaluate`, :mod:`.sweep` and :mod:`.calibrate`."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import cv2

from ..commandline import (
    add_search_arguments,
    command_line,
    limit_threads,
    parse_size,
    relative_path,
    search_options,
)
from ..eye.backends import DETECTOR_NAMES, backend_named
from ..eye.cnn import CNN_CONFIDENCE, CnnSpec
from ..eye.detectors import DetectorSpec
from ..eye.fovea import MIN_PATCH_SIDE, FoveaOptions
from ..eye.haar import PAPER_SCALE_FACTOR
from ..eye.model import default_model_dir
from ..plotting import require_pyplot
from . import upgrade
from .calibrate import calibrate_no_face_prior, store_prior
from .composites import every_face_calibration
from .dataset import load_dataset
from .evaluate import evaluate_items, false_positive_rates, outcomes_to_rows, report
from .fitting import OBSERVATIONS, TABLE_PRIORS, EyeGeometry, fit
from .folds import backend_lookup, seeded_order, seeded_subset
from .sweep import SweepOptions, sweep_scale_factors


def _fovea_options(args: argparse.Namespace) -> FoveaOptions:
    """The fovea of ``fit``'s options."""
    return FoveaOptions(
        restrict_sizes=args.restrict_sizes,
        count_cap=args.count_cap,
        max_patch=parse_size(args.max_patch, min_side=MIN_PATCH_SIDE, option="--max-patch") if args.max_patch else None,
        min_face_px=args.min_face_px,
        confidence_bins=tuple(float(b) for b in args.confidence_bins.split(",")) if args.confidence_bins else (),
        input_multiple=args.input_multiple,
        align_tolerance=args.align_tolerance,
    )


def _detector_spec(args: argparse.Namespace) -> DetectorSpec:
    """The detector of ``fit``'s options: the backend ``--detector`` with its parameters."""
    spec = backend_named(args.detector)()
    if args.scale_factor is not None:
        spec = spec.with_scale_factor(args.scale_factor)
    if args.cnn_confidence is not None:
        if not isinstance(spec, CnnSpec):
            raise ValueError(f"--cnn-confidence applies to the cnn detector, not {args.detector}")
        spec = dataclasses.replace(spec, confidence=args.cnn_confidence)
    return spec


def cmd_fit(args: argparse.Namespace) -> int:
    """Fit the observation tables on a dataset and its hold-out folds; write the model folder."""
    # images are fitted in a seeded random order, so that an interrupted fit (resumed
    # from --stats) and a --limit N fit both hold a random sample of the dataset
    items = seeded_order(load_dataset(args.data), args.limit, args.fold_seed)
    geometry = EyeGeometry(
        fovea=_fovea_options(args),
        detector=_detector_spec(args),
        no_face_guard=args.no_face_guard,
        observation=args.observation,
    )
    out = Path(args.out)
    report_ = fit(
        items,
        out,
        geometry,
        dataset=str(Path(args.data).name),
        command=command_line(),
        folds=args.folds,
        fold_seed=args.fold_seed,
        jobs=args.jobs,
        stats_path=Path(args.stats) if args.stats else None,
        table_prior=args.table_prior,
    )
    print(f"fitted {report_.n_images} images in {report_.seconds:.0f} s -> {out} (+{len(report_.fold_dirs)} folds)")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    """MI-POMDP and the full-image baseline side by side (Table II); print, and write JSON and figures."""
    if args.plots:
        require_pyplot()
    if args.threads is not None:
        limit_threads(args.threads)
    items = seeded_subset(load_dataset(args.data), args.limit, args.seed)
    model_dir = Path(args.model) if args.model else default_model_dir(args.detector)
    backend_for, base, kept = backend_lookup(model_dir, items, args.folds, args.kernel)
    if len(kept) < len(items):
        print(f"note: {len(items) - len(kept)} images were not in the fitted folds (a subset fit); evaluating the other {len(kept)}")
        items = kept
    spec = base.detectors.spec_for(args.scale_factor)
    options = search_options(args, seed=args.seed)
    t0 = time.perf_counter()
    outcomes = evaluate_items(items, backend_for, options, scale_factor=args.scale_factor)
    result = report(outcomes)
    result.update(
        {
            "command": command_line(),
            "dataset": relative_path(args.data),
            "model": relative_path(model_dir),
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
        result["face_free"] = false_positive_rates(sub, backend_for, options, scale_factor=args.scale_factor)
    if args.two_faces:
        result["two_faces"] = every_face_calibration(items, backend_for, options, args.two_faces)
    _print_table(result)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        per_image = Path(args.json).with_suffix(".images.json")
        per_image.write_text(json.dumps(outcomes_to_rows(outcomes)) + "\n")
        print(f"wrote {args.json} and {per_image}")
    if args.plots:
        from .plots import error_by_face_size, fig14_time_vs_size

        for path in (fig14_time_vs_size(outcomes, Path(args.plots)), error_by_face_size(result, Path(args.plots))):
            print(f"wrote {path}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Set the models' "no face" prior so that a target share of face-free crops is called a face.

    Crops come from images *after* the first ``--skip`` (the false-positive measurement of
    ``evaluate --face-free`` uses the first ones); see :mod:`.calibrate`.
    """
    root = Path(args.model) if args.model else default_model_dir()
    items = load_dataset(args.data)[args.skip : args.skip + args.n]
    calibration = calibrate_no_face_prior(items, root, args.folds, search_options(args), args.target_fpr)
    record = calibration.record(command_line())
    store_prior(root, args.folds, calibration.no_face_prior, record)
    print(json.dumps(record, indent=2))
    return 0


def cmd_calibrate_decision(args: argparse.Namespace) -> int:
    """Choose the calibrated models' face/no-face threshold on face-free crops (:mod:`.decision`).

    Crops come from images after the first ``--skip``, as for ``calibrate``."""
    from .decision import calibrate_decision, store_decision

    if args.threads is not None:
        limit_threads(args.threads)
    root = Path(args.model)
    items = load_dataset(args.data)[args.skip : args.skip + args.n]
    decision = calibrate_decision(items, root, args.folds, search_options(args), target_fpr=args.target_fpr,
                                  within_full=args.within_full)
    record = decision.record(command_line())
    store_decision(root, args.folds, decision.threshold, record)
    print(json.dumps(record, indent=2))
    return 0


def cmd_calibrate_probability(args: argparse.Namespace) -> int:
    """Fit each model's probability calibration on its training images (:mod:`.probability`)."""
    from .probability import calibrate_probabilities

    if args.threads is not None:
        limit_threads(args.threads)
    records = calibrate_probabilities(
        load_dataset(args.data), Path(args.model), args.folds, search_options(args), pairs=args.pairs,
        mapping=args.map, stats_path=Path(args.stats) if args.stats else None, per_fold=args.per_fold,
        command=command_line(), later_faces=args.later_faces,
    )
    print(json.dumps({"command": command_line(), "models": records}, indent=2))
    return 0


def _print_point(point: dict) -> None:
    """One scaleFactor's line of ``sweep``."""
    a, b = point["mipomdp"], point["full"]
    print(f"scaleFactor {point['scale_factor']:.1f}: MI-POMDP {a['mean_ms']:.1f} ms, error {a['mean_grid_error']:.2f}; "
          f"full {b['mean_ms']:.1f} ms, error {b['mean_grid_error']:.2f}")


def cmd_sweep(args: argparse.Namespace) -> int:
    """Fig. 15: refit the tables per scaleFactor and evaluate both methods k-fold at each."""
    from .plots import fig15_speed_accuracy

    require_pyplot()
    if args.threads is not None:
        limit_threads(args.threads)
    items = seeded_order(load_dataset(args.data), args.limit, args.seed)
    sweep = SweepOptions(
        scale_factors=tuple(float(x) for x in args.scale_factors.split(",")),
        folds=args.folds, seed=args.seed, restrict_sizes=args.restrict_sizes, jobs=args.jobs,
        stats_dir=Path(args.stats_dir),
    )
    options = search_options(args, seed=args.seed)
    points = sweep_scale_factors(items, sweep, options, on_point=_print_point)
    out = {"command": command_line(), "n_images": len(items), "folds": args.folds, "points": points,
           "options": dict(options.__dict__), "note": "tables refitted per scaleFactor on the same images; 7-fold"}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json} and {fig15_speed_accuracy(points, Path(args.plots))}")
    return 0


TABLE_ROWS = (
    ("Mean runtime (ms)", "mean_ms", "{:.1f}"),
    ("Median runtime (ms)", "median_ms", "{:.1f}"),
    ("Scaling (ms/1000px)", "ms_per_kpx", "{:.3f}"),
    ("Error (grid cells)", "mean_grid_error", "{:.2f}"),
    ("Hit rate (<=1.5 cells)", "hit_rate", "{:.3f}"),
    ("Box IoU>=0.5 rate", "iou50_rate", "{:.3f}"),
    ("Mean fixations", "mean_fixations", "{:.2f}"),
)
"""The rows of ``evaluate``'s printed table: label, summary key, format."""


def _print_table(result: dict) -> None:
    """``evaluate``'s table (Table II's layout): one row per measure, one column per method."""
    ms = result["methods"]
    print(f"{'Measure':<26}{'MI-POMDP':>12}{'Full image':>12}")
    for label, key, fmt in TABLE_ROWS:
        a = fmt.format(ms["mipomdp"][key]) if ms.get("mipomdp") else "-"
        b = fmt.format(ms["full"][key]) if ms.get("full") else "-"
        print(f"{label:<26}{a:>12}{b:>12}")
    if "face_free" in result:
        ff = result["face_free"]
        print(f"{'False positives (crops)':<26}{ff['mipomdp']['false_positive_rate']:>12.3f}{ff['full']['false_positive_rate']:>12.3f}")
    if "two_faces" in result:
        tf = result["two_faces"]
        print(f"every face (max_faces=2, {tf['n_composites']} two-face composites + their singles): ECE {tf['ece']:.3f}; "
              f"both faces found {tf['both_found_rate']:.3f}, a stray second face {tf['stray_second_face_rate']:.3f}")
    if "speedup" in result:
        print(f"speedup (mean ms ratio): {result['speedup']:.2f}x; median per-image ratio: {result['median_speedup']:.2f}x; images: {result['n_images']}")


def _add_fit(sub: argparse._SubParsersAction) -> None:
    """``fit``'s options."""
    p = sub.add_parser("fit", help="fit the multinomial observation model on a dataset (Section V-C)")
    p.add_argument("--data", required=True, help="dataset folder (images/ + labels.csv)")
    p.add_argument("--out", required=True, help="model folder to write, e.g. models/genki-haar")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--folds", type=int, default=7, help="also write this many hold-out fold models (0: none)")
    p.add_argument("--fold-seed", type=int, default=0)
    p.add_argument("--limit", type=int, default=None, help="use a seeded random subset of N images")
    p.add_argument("--scale-factor", type=float, default=None, help=f"the cascade's pyramid step (default {PAPER_SCALE_FACTOR})")
    p.add_argument("--detector", default="haar", choices=DETECTOR_NAMES, help="detector backend: haar (default) or cnn (needs .[cnn])")
    p.add_argument("--restrict-sizes", action="store_true", help="limit each patch to the face sizes it is responsible for")
    p.add_argument("--stats", default=None, help="cache the per-image statistics here (.npz)")
    p.add_argument("--count-cap", type=int, default=FoveaOptions.count_cap, help="C_max (default 9)")
    p.add_argument("--confidence-bins", default=None, help="score-bin lower edges for the observation alphabet, e.g. 0.2,0.5,0.8 (scored detectors)")
    p.add_argument("--max-patch", default=None, help="bounded glimpses: render every patch at most LONGxSHORT px, e.g. 320x240 (default: the paper's rule)")
    p.add_argument("--min-face-px", type=int, default=FoveaOptions.min_face_px, help="with --max-patch: the smallest face (px) the search must still find")
    p.add_argument("--input-multiple", type=int, default=FoveaOptions.input_multiple,
                   help="with --max-patch: the detector pads its input to multiples of this (the cnn: 32); patches "
                        "are rendered at the finest resolution that padded size holds (default 1: no padding)")
    p.add_argument("--align-tolerance", type=float, default=FoveaOptions.align_tolerance,
                   help="with --input-multiple: render a patch up to this fraction coarser when that reaches a smaller "
                        "padded size (default 0)")
    p.add_argument("--cnn-confidence", type=float, default=None, help=f"score threshold of the cnn detector (default {CNN_CONFIDENCE})")
    p.add_argument("--no-face-guard", type=int, default=0, help="leave cells this close to the face out of the 'no face' counts (0: the paper)")
    p.add_argument("--observation", choices=OBSERVATIONS, default="fixation",
                   help="fixation: the paper's tables (every patch counted at every fixation); patch: each distinct patch is one observation, counted once")
    p.add_argument("--table-prior", choices=TABLE_PRIORS, default="uniform", help="Dirichlet prior of the tables: ones (the paper) or pooled over offsets")
    p.set_defaults(func=cmd_fit)


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    """``evaluate``'s options."""
    p = sub.add_parser("evaluate", help="MI-POMDP vs the full-image baseline, side by side (Table II)")
    p.add_argument("--data", required=True)
    p.add_argument("--model", default=None, help="model folder (default: the shipped model of --detector)")
    p.add_argument("--detector", default="haar", choices=DETECTOR_NAMES, help="which shipped model to use when --model is not given")
    p.add_argument("--folds", type=int, default=0, help="cross-validate with the model's hold-out folds")
    p.add_argument("--limit", type=int, default=None, help="a seeded random subset of N images")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1: single-threaded)")
    p.add_argument("--json", default=None, help="write the summary here (+ per-image rows beside it)")
    p.add_argument("--plots", default=None, help="write figures (Fig. 14) into this folder")
    p.add_argument("--scale-factor", type=float, default=None, help="override the detector's scaleFactor")
    p.add_argument("--face-free", type=int, default=0, help="also measure false positives on N face-free crops")
    p.add_argument("--two-faces", type=int, default=0,
                   help="also measure every reported face's probability (max_faces=2) on N two-face composites of "
                        "held-out images and on their first images alone")
    p.add_argument("--kernel", default=None, help="policy kernel: 'toolbox', or NAME for kernel-NAME.npz in each model folder (default: the model's)")
    add_search_arguments(p)
    p.set_defaults(func=cmd_evaluate)


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    """``sweep``'s options."""
    p = sub.add_parser("sweep", help="Fig. 15: time vs error over scaleFactor, tables refitted per value, 7-fold")
    p.add_argument("--data", required=True)
    p.add_argument("--scale-factors", default="1.1,1.2,1.3,1.4,1.5,1.6,1.7,1.8,1.9,2.0")
    p.add_argument("--limit", type=int, default=700, help="a seeded random subset of N images")
    p.add_argument("--folds", type=int, default=SweepOptions.folds)
    p.add_argument("--seed", type=int, default=SweepOptions.seed)
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--restrict-sizes", action="store_true")
    p.add_argument("--stats-dir", default=str(SweepOptions.stats_dir), help="where the per-scaleFactor statistics are cached")
    p.add_argument("--json", required=True)
    p.add_argument("--plots", required=True)
    add_search_arguments(p)
    p.set_defaults(func=cmd_sweep)


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    """``calibrate``'s options."""
    p = sub.add_parser("calibrate", help="set the 'no face' prior from face-free crops (target false-positive rate)")
    p.add_argument("--data", required=True)
    p.add_argument("--model", default=None)
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--skip", type=int, default=500, help="leave the first N images for evaluate --face-free")
    p.add_argument("--n", type=int, default=1500, help="images whose face-free crops calibrate")
    p.add_argument("--target-fpr", type=float, default=0.05)
    add_search_arguments(p)
    p.set_defaults(func=cmd_calibrate)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``fit``, ``evaluate``, ``sweep``, ``calibrate``, ``calibrate-probability`` and
    ``calibrate-decision`` to an argparse ``subparsers`` object."""
    _add_fit(sub)
    _add_evaluate(sub)
    _add_sweep(sub)
    _add_calibrate(sub)
    upgrade.register(sub)
    p = sub.add_parser("calibrate-probability", help="fit each model's face-probability calibration on its training images")
    p.add_argument("--data", required=True)
    p.add_argument("--model", required=True, help="model folder of a fit with --folds")
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--pairs", choices=("halves", "folds"), default="halves",
                   help="halves: each model's training images in halves, tables rebuilt from --stats; "
                   "folds: every fold model's held-out searches, fold k calibrated on the other folds' (cross-fitting)")
    p.add_argument("--map", choices=("platt", "isotonic"), default="platt", help="Platt scaling or isotonic regression")
    p.add_argument("--stats", default=None, help="the per-image statistics of the model's fit (fit --stats; --pairs halves)")
    p.add_argument("--per-fold", type=int, default=600, help="training images searched per model (--pairs halves)")
    p.add_argument("--later-faces", action="store_true",
                   help="also fit the second and later faces' calibration (max_faces > 1) on two-face composites of the "
                        "same training images (--pairs halves)")
    p.add_argument("--threads", type=int, default=1)
    add_search_arguments(p)
    p.set_defaults(func=cmd_calibrate_probability)
    p = sub.add_parser("calibrate-decision",
                       help="choose a calibrated model's face/no-face threshold on face-free crops of training images")
    p.add_argument("--data", required=True)
    p.add_argument("--model", required=True, help="model folder of a fit with --folds, with a probability calibration")
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--skip", type=int, default=500, help="leave the first N images for evaluate --face-free")
    p.add_argument("--n", type=int, default=1500, help="images whose face-free crops choose the threshold")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--target-fpr", type=float, help="share of face-free crops allowed to come out as a face")
    target.add_argument("--within-full", type=float,
                        help="allowed share above the full scan's own rate on the same crops (e.g. 0.03)")
    p.add_argument("--threads", type=int, default=1)
    add_search_arguments(p)
    p.set_defaults(func=cmd_calibrate_decision)
