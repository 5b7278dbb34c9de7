"""The ``digital-eye`` command: serve, detect, fit, evaluate, benchmark, scenes, simulate.

Every subcommand lives in the module that owns it and registers itself through a
``register(subparsers)`` function; this file only wires them up and turns expected
failures (bad files, bad options) into one clear message and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import cv2

from . import __version__
from .api import commands as api_commands
from .eye.baseline import full_scan
from .eye.detectors import ImageError
from .eye.model import EyeModel, default_model_dir
from .bench import commands as bench_commands
from .bench import scenes_commands
from .commandline import add_search_arguments, search_options
from .fit import commands as fit_commands
from .fit.dataset import DatasetError
from .sim import commands as sim_commands
from .train import commands as train_commands


def cmd_detect(args: argparse.Namespace) -> int:
    """Find the face in one image file and print it (or the whole result as JSON)."""
    from .eye.search import search

    path = Path(args.image)
    if not path.is_file():
        raise CliError(f"no such file: {path}")
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if gray is None:
        raise CliError(f"{path} is not an image OpenCV can read")
    model = EyeModel.load(args.model or default_model_dir())
    detector = model.detector.build()
    options = search_options(args, seed=args.seed)
    if args.trace or args.json:
        options = type(options)(**{**options.__dict__, "trace": True})
    if args.method == "full":
        result = full_scan(gray, model, detector, max_faces=options.max_faces)
    else:
        result = search(gray, model, detector, options)
    if args.json:
        d = asdict(result)
        if not args.trace:
            d.pop("fixations")
        print(json.dumps(d, indent=2))
        return 0
    w, h = result.image_size
    print(f"{path.name}: {w}x{h}, {result.method}, {result.n_fixations} fixations, {result.search_ms:.1f} ms")
    if not result.faces:
        print(f"  no face (P(no face) = {result.no_face_probability:.3f})")
    for f in result.faces:
        b = f.box
        print(f"  face at ({f.center[0]:.0f}, {f.center[1]:.0f}) cell {f.cell} p={f.probability:.3f} box x={b.x} y={b.y} w={b.w} h={b.h}")
    if args.trace:
        for fx in result.fixations:
            print(f"  #{fx.index} cell {fx.cell} detections={fx.detections} max_p={fx.max_probability:.3f} H={fx.entropy:.2f} t={fx.ms:.1f} ms")
    return 0


class CliError(Exception):
    """An expected failure: printed as one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="digital-eye",
        description="Foveated face search (Butko & Movellan, Infomax Control of Eye Movements).",
    )
    parser.add_argument("--version", action="version", version=f"digital-eye {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("detect", help="find the face in one image")
    p.add_argument("image")
    p.add_argument("--model", default=None, help="model folder (default: the embedded model)")
    p.add_argument("--method", choices=("mipomdp", "full"), default="mipomdp")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--trace", action="store_true", help="include the fixation trace")
    p.add_argument("--seed", type=int, default=None)
    add_search_arguments(p)
    p.set_defaults(func=cmd_detect)

    api_commands.register(sub)
    fit_commands.register(sub)
    bench_commands.register(sub)
    train_commands.register(sub)
    sim_commands.register(sub)
    scenes_commands.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, DatasetError, ImageError, FileNotFoundError, ValueError) as exc:
        print(f"digital-eye {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
