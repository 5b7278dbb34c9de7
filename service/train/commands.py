"""``digital-eye train-kernel``, ``plot-kernel`` and ``use-kernel``: the eye's policy kernel.

``register(subparsers)`` adds the three commands::

    digital-eye train-kernel --model models/genki-haar --folds 7 --epochs 60 --curves docs/results/kernel_training.json
    digital-eye plot-kernel  --model models/genki-haar --curves docs/results/kernel_training.json --out docs/figures
    digital-eye use-kernel trained --model models/genki-haar
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from ..commandline import command_line, relative_path
from ..eye.kernel import RadialKernel
from ..eye.model import EyeModel, default_model_dir
from .eye_training import FINAL_EPOCHS, EyeTrainOptions, train_eye_kernel

TRAINED_KERNEL_FILE = "kernel-trained.npz"
"""Where ``train-kernel`` stores a folder's kernel (``use-kernel trained`` selects it)."""
TOOLBOX = "toolbox"
"""``use-kernel``'s name for the toolbox heuristic (a Gaussian 5 x 5 blur) instead of a file."""


def _model_root(args: argparse.Namespace) -> Path:
    return Path(args.model) if args.model else default_model_dir()


def cmd_train_kernel(args: argparse.Namespace) -> int:
    """Train the eye's kernel on a model's tables (and its folds'), store it beside them."""
    root = _model_root(args)
    folders = [root] + ([root / "folds" / f"fold-{f}" for f in range(args.folds)] if args.folds else [])
    options = EyeTrainOptions(
        epochs=args.epochs, episodes=args.episodes, lr=args.lr, horizon=args.horizon, init_gain=args.init_gain
    )
    curves = {}
    for i, folder in enumerate(folders):
        model = EyeModel.load(folder)
        rng = np.random.default_rng(args.seed + i)
        kernel, result = train_eye_kernel(model.observation, options, rng)
        prov = {**kernel.provenance, "command": command_line(), "tables": relative_path(folder), "seed": args.seed + i,
                "tables_version": model.version}
        kernel = dataclasses.replace(kernel, provenance=prov)
        kernel.save(folder / TRAINED_KERNEL_FILE)
        curves[relative_path(folder)] = result.returns.tolist()
        print(f"{folder}: return {result.returns[:FINAL_EPOCHS].mean():.2f} -> {result.returns[-FINAL_EPOCHS:].mean():.2f} in {result.seconds:.0f} s")
    if args.curves:
        Path(args.curves).parent.mkdir(parents=True, exist_ok=True)
        Path(args.curves).write_text(json.dumps({"command": command_line(), "options": options.__dict__, "returns": curves}) + "\n")
    return 0


def cmd_plot_kernel(args: argparse.Namespace) -> int:
    """Figure of the toolbox and trained kernels and the training curves."""
    from .plots import eye_kernel_figure

    root = _model_root(args)
    kernels = {
        "toolbox heuristic (Gaussian 5x5)": RadialKernel.toolbox_heuristic(EyeModel.load(root).grid_size),
        "trained (all images)": RadialKernel.load(root / TRAINED_KERNEL_FILE),
    }
    curves = {}
    if args.curves:
        data = json.loads(Path(args.curves).read_text())["returns"]
        curves = {Path(k).name: v for k, v in data.items()}
    print(f"wrote {eye_kernel_figure(kernels, curves, Path(args.out))}")
    return 0


def cmd_use_kernel(args: argparse.Namespace) -> int:
    """Make ``kernel-NAME.npz`` (or the toolbox heuristic) the model's default kernel."""
    root = _model_root(args)
    folders = [root] + sorted((root / "folds").glob("fold-*")) if (root / "folds").is_dir() else [root]
    for folder in folders:
        model = EyeModel.load(folder)
        if args.kernel == TOOLBOX:
            kernel = RadialKernel.toolbox_heuristic(model.grid_size)
        else:
            kernel = RadialKernel.load(folder / f"kernel-{args.kernel}.npz")
        model.with_kernel(kernel).save(folder)
        print(f"{folder}: kernel = {args.kernel}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``train-kernel``, ``plot-kernel`` and ``use-kernel``."""
    defaults = EyeTrainOptions()
    p = sub.add_parser("train-kernel", help="learn the eye's policy kernel by policy gradient on the fitted tables")
    p.add_argument("--model", default=None, help="model folder (default: the embedded model)")
    p.add_argument("--folds", type=int, default=0, help="also train one kernel per hold-out fold (on that fold's tables)")
    p.add_argument("--epochs", type=int, default=defaults.epochs)
    p.add_argument("--episodes", type=int, default=defaults.episodes)
    p.add_argument("--lr", type=float, default=defaults.lr)
    p.add_argument("--horizon", type=int, default=defaults.horizon, help="episode length = the deployed max_fixations")
    p.add_argument("--init-gain", type=float, default=defaults.init_gain)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--curves", default=None, help="write the learning curves (JSON) here")
    p.set_defaults(func=cmd_train_kernel)

    p = sub.add_parser("plot-kernel", help="figure of the eye's kernels and their training curves")
    p.add_argument("--model", default=None)
    p.add_argument("--curves", default=None, help="the JSON written by train-kernel --curves")
    p.add_argument("--out", required=True, help="folder for the PNG")
    p.set_defaults(func=cmd_plot_kernel)

    p = sub.add_parser("use-kernel", help="make a stored kernel the model's default (in the model and its folds)")
    p.add_argument("kernel", help="'toolbox' or NAME of kernel-NAME.npz")
    p.add_argument("--model", default=None)
    p.set_defaults(func=cmd_use_kernel)
