"""``digital-eye fit`` and ``digital-eye evaluate``: thin command-line clients of the engine."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from ..eye.detectors import DetectorSpec
from ..eye.fovea import FoveaOptions
from ..eye.model import EyeModel, default_model_dir
from ..eye.results import POLICIES, SearchOptions
from .dataset import DatasetError, LabelledImage, load_dataset, read_gray
from .evaluate import evaluate_items, false_positive_rates, outcomes_to_rows, report
from .fit import EyeGeometry, fit
from .scenes import parse_size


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
    p.add_argument("--fallback", choices=("none", "full"), default="none", help="scan the whole image when the eye finds no face")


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
        fallback=args.fallback,
        seed=seed,
        trace=False,
    )


def cmd_fit(args: argparse.Namespace) -> int:
    items = load_dataset(args.data)
    # images are fitted in a seeded random order, so that an interrupted fit (resumed
    # from --stats) and a --limit N fit both hold a random sample of the dataset
    order = np.random.default_rng(args.fold_seed).permutation(len(items))
    items = [items[i] for i in order[: args.limit]]
    extra = {} if args.cnn_confidence is None else {"confidence": args.cnn_confidence}
    geometry = EyeGeometry(
        fovea=FoveaOptions(
            restrict_sizes=args.restrict_sizes,
            count_cap=args.count_cap,
            max_patch=parse_size(args.max_patch, min_side=8, option="--max-patch") if args.max_patch else None,
            min_face_px=args.min_face_px,
            confidence_bins=tuple(float(b) for b in args.confidence_bins.split(",")) if args.confidence_bins else (),
            refine=args.refine,
        ),
        detector=DetectorSpec(name=args.detector, scale_factor=args.scale_factor, extra=extra),
        no_face_guard=args.no_face_guard,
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
        table_prior=args.table_prior,
    )
    print(f"fitted {report_.n_images} images in {report_.seconds:.0f} s -> {out} (+{len(report_.fold_dirs)} folds)")
    return 0


def _with_kernel(model: EyeModel, folder: Path, kernel: str | None) -> EyeModel:
    """The model with ``kernel-NAME.npz`` from its folder (or the toolbox heuristic)."""
    from ..eye.kernel import RadialKernel

    if kernel is None:
        return model
    if kernel == "toolbox":
        return model.with_kernel(RadialKernel.toolbox_heuristic(model.grid_size))
    return model.with_kernel(RadialKernel.load(folder / f"kernel-{kernel}.npz"))


def _fold_models(model_dir: Path, items: list[LabelledImage], folds: int, kernel: str | None = None) -> tuple[list[EyeModel], dict[str, int]]:
    """Load ``model_dir/folds/fold-i`` and map every item to the fold that held it out."""
    models = []
    fold_of: dict[str, int] = {}
    for f in range(folds):
        fdir = model_dir / "folds" / f"fold-{f}"
        m = _with_kernel(EyeModel.load(fdir), fdir, kernel)
        models.append(m)
        for name in m.provenance.get("held_out", []):
            fold_of[name] = f
    if not any(it.name in fold_of for it in items):
        raise DatasetError(
            f"no image of this dataset is in a fold of {model_dir}; "
            "fit the folds on this dataset first (digital-eye fit --folds 7)"
        )
    return models, fold_of


def seeded_subset(items: list[LabelledImage], limit: int | None, seed: int) -> list[LabelledImage]:
    """A seeded random ``limit`` of the items, in their original order (all if ``None``)."""
    if limit is None or limit >= len(items):
        return items
    keep = np.sort(np.random.default_rng(seed).permutation(len(items))[:limit])
    return [items[i] for i in keep]


def model_lookup(
    model_dir: Path, items: list[LabelledImage], folds: int, kernel: str | None = None
) -> tuple[Callable[[int], EyeModel], EyeModel, list[LabelledImage]]:
    """Which model answers for each item: with ``folds``, the fold model that held it out.

    Returns
    -------
    model_for : callable
        ``model_for(i)`` is the model for ``kept[i]``.
    base : EyeModel
        One of the models (for the detector and geometry they share).
    kept : list of LabelledImage
        The items a model can answer for without having been fitted on them (all of
        ``items`` without folds; with folds, those in some fold's held-out list).
    """
    if not folds:
        base = _with_kernel(EyeModel.load(model_dir), model_dir, kernel)
        return (lambda i: base), base, items
    models, fold_of = _fold_models(model_dir, items, folds, kernel)
    kept = [it for it in items if it.name in fold_of]
    idx = [fold_of[it.name] for it in kept]
    return (lambda i: models[idx[i]]), models[0], kept


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.threads is not None:
        cv2.setNumThreads(args.threads)
        os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    items = seeded_subset(load_dataset(args.data), args.limit, args.seed)
    model_dir = Path(args.model) if args.model else default_model_dir(args.detector)
    model_for, base, kept = model_lookup(model_dir, items, args.folds, args.kernel)
    if len(kept) < len(items):
        print(f"note: {len(items) - len(kept)} images were not in the fitted folds (a subset fit); evaluating the other {len(kept)}")
        items = kept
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
        from .plots import error_by_face_size, fig14_time_vs_size

        for path in (fig14_time_vs_size(outcomes, Path(args.plots)), error_by_face_size(result, Path(args.plots))):
            print(f"wrote {path}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Set the models' "no face" prior so that a target share of face-free crops is called a face.

    With the default stop rules the fixations do not depend on the prior, only the final
    decision does: "face" iff ``log sum_j exp(E_j) / N > log(pi / (1 - pi))`` (E: the
    accumulated evidence). So the evidence statistic of each crop is computed once and the
    prior is its ``1 - target`` quantile. Crops come from images *after* the first
    ``--skip`` (the false-positive measurement of ``evaluate --face-free`` uses the first
    ones), each searched with the model of the fold that held its image out.
    """
    import dataclasses

    from .evaluate import face_free_crop
    from ..eye.search import search

    root = Path(args.model) if args.model else default_model_dir()
    items = load_dataset(args.data)[args.skip : args.skip + args.n]
    models, fold_of = _fold_models(root, items, args.folds)
    detector = models[0].detector.build()
    options = dataclasses.replace(search_options(args), no_face_prior=0.5)
    stats = []
    for it in items:
        if it.name not in fold_of:
            continue
        crop = face_free_crop(read_gray(it.path), it.box)
        if crop is None or min(crop.shape) < models[0].grid_size:
            continue
        res = search(crop, models[fold_of[it.name]], detector, options)
        p = min(max(res.no_face_probability, 1e-300), 1 - 1e-16)
        stats.append(float(np.log1p(-p) - np.log(p)))  # evidence log-odds at prior 0.5
    s = np.sort(np.array(stats))
    threshold = float(np.quantile(s, 1.0 - args.target_fpr))
    prior = float(1.0 / (1.0 + np.exp(-threshold)))
    prior = min(prior, 0.999999)
    record = {"command": _command_line(), "n_crops": len(s), "target_false_positive_rate": args.target_fpr,
              "evidence_threshold": threshold, "no_face_prior": prior,
              "false_positive_rate_at_0.5": float((s > 0).mean())}
    folders = [root] + [root / "folds" / f"fold-{f}" for f in range(args.folds)]
    for folder in folders:
        m = EyeModel.load(folder)
        m = dataclasses.replace(m, no_face_prior=prior, provenance={**m.provenance, "no_face_calibration": record})
        m.save(folder)
    print(json.dumps(record, indent=2))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """Fig. 15: refit the tables per scaleFactor and evaluate both methods 7-fold at each."""
    from .dataset import fold_assignment
    from .fit import StatsCache, collect_stats, tables_from_stats, build_model
    from .plots import fig15_speed_accuracy
    from ..eye.kernel import RadialKernel

    if args.threads is not None:
        cv2.setNumThreads(args.threads)
    items = load_dataset(args.data)
    order = np.random.default_rng(args.seed).permutation(len(items))
    items = [items[i] for i in order[: args.limit]]
    assign = fold_assignment(len(items), args.folds, args.seed)
    options = search_options(args, seed=args.seed)
    points = []
    for sf in [float(x) for x in args.scale_factors.split(",")]:
        geometry = EyeGeometry(fovea=FoveaOptions(restrict_sizes=args.restrict_sizes), detector=DetectorSpec(scale_factor=sf))
        suffix = "-restrict" if args.restrict_sizes else ""
        cache = StatsCache(Path(args.stats_dir) / f"sf{sf:.1f}{suffix}.stats.npz", geometry)
        todo = [it for it in items if it.name not in cache.rows]
        if todo:
            cache.add(todo, collect_stats(todo, geometry, jobs=args.jobs))
            cache.save()
        stats = np.stack([cache.rows[it.name] for it in items])
        kernel = RadialKernel.toolbox_heuristic(geometry.grid_size)
        models = [
            build_model(f"sf{sf}-fold{f}", tables_from_stats(stats, assign != f), geometry, kernel, {}, 0.5)
            for f in range(args.folds)
        ]
        outcomes = evaluate_items(items, lambda i: models[assign[i]], geometry.detector.build(), options, desc=f"scaleFactor {sf:.1f}")
        rep = report(outcomes)
        points.append({"scale_factor": sf, **rep["methods"], "speedup": rep["speedup"]})
        print(f"scaleFactor {sf:.1f}: MI-POMDP {rep['methods']['mipomdp']['mean_ms']:.1f} ms, error {rep['methods']['mipomdp']['mean_grid_error']:.2f}; "
              f"full {rep['methods']['full']['mean_ms']:.1f} ms, error {rep['methods']['full']['mean_grid_error']:.2f}")
    out = {"command": _command_line(), "n_images": len(items), "folds": args.folds, "points": points,
           "options": dict(options.__dict__), "note": "tables refitted per scaleFactor on the same images; 7-fold"}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json} and {fig15_speed_accuracy(points, Path(args.plots))}")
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
    p.add_argument("--detector", default="haar", help="detector backend: haar (default) or cnn (needs .[cnn])")
    p.add_argument("--restrict-sizes", action="store_true", help="limit each patch to the face sizes it is responsible for")
    p.add_argument("--stats", default=None, help="cache the per-image statistics here (.npz)")
    p.add_argument("--count-cap", type=int, default=FoveaOptions.count_cap, help="C_max (default 9)")
    p.add_argument("--confidence-bins", default=None, help="score-bin lower edges for the observation alphabet, e.g. 0.2,0.5,0.8 (scored detectors)")
    p.add_argument("--max-patch", default=None, help="bounded glimpses: render every patch at most LONGxSHORT px, e.g. 320x240 (default: the paper's rule)")
    p.add_argument("--min-face-px", type=int, default=FoveaOptions.min_face_px, help="with --max-patch: the smallest face (px) the search must still find")
    p.add_argument("--cnn-confidence", type=float, default=None, help="score threshold of the cnn detector (default 0.3)")
    p.add_argument("--refine", action="store_true", help="foveal refinement: one sharp look at the found face sets its box and cell")
    p.add_argument("--no-face-guard", type=int, default=0, help="leave cells this close to the face out of the 'no face' counts (0: the paper)")
    p.add_argument("--table-prior", choices=("uniform", "pooled"), default="uniform", help="Dirichlet prior of the tables: ones (the paper) or pooled over offsets")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("evaluate", help="MI-POMDP vs the full-image baseline, side by side (Table II)")
    p.add_argument("--data", required=True)
    p.add_argument("--model", default=None, help="model folder (default: the shipped model of --detector)")
    p.add_argument("--detector", default="haar", choices=("haar", "cnn"), help="which shipped model to use when --model is not given")
    p.add_argument("--folds", type=int, default=0, help="cross-validate with the model's hold-out folds")
    p.add_argument("--limit", type=int, default=None, help="a seeded random subset of N images")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1: single-threaded)")
    p.add_argument("--json", default=None, help="write the summary here (+ per-image rows beside it)")
    p.add_argument("--plots", default=None, help="write figures (Fig. 14) into this folder")
    p.add_argument("--scale-factor", type=float, default=None, help="override the detector's scaleFactor")
    p.add_argument("--face-free", type=int, default=0, help="also measure false positives on N face-free crops")
    p.add_argument("--kernel", default=None, help="policy kernel: 'toolbox', or NAME for kernel-NAME.npz in each model folder (default: the model's)")
    add_search_arguments(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("sweep", help="Fig. 15: time vs error over scaleFactor, tables refitted per value, 7-fold")
    p.add_argument("--data", required=True)
    p.add_argument("--scale-factors", default="1.1,1.2,1.3,1.4,1.5,1.6,1.7,1.8,1.9,2.0")
    p.add_argument("--limit", type=int, default=700, help="a seeded random subset of N images")
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--restrict-sizes", action="store_true")
    p.add_argument("--stats-dir", default="cache", help="where the per-scaleFactor statistics are cached")
    p.add_argument("--json", required=True)
    p.add_argument("--plots", required=True)
    add_search_arguments(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("calibrate", help="set the 'no face' prior from face-free crops (target false-positive rate)")
    p.add_argument("--data", required=True)
    p.add_argument("--model", default=None)
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--skip", type=int, default=500, help="leave the first N images for evaluate --face-free")
    p.add_argument("--n", type=int, default=1500, help="images whose face-free crops calibrate")
    p.add_argument("--target-fpr", type=float, default=0.05)
    add_search_arguments(p)
    p.set_defaults(func=cmd_calibrate)
