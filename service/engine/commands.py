"""``digital-eye detect``: one image file through the front door, as the service answers it."""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import asdict
from pathlib import Path

from ..commandline import add_search_arguments, search_options
from ..eye.model import default_model_dir
from ..eye.results import METHODS, MIPOMDP, SearchResult
from ..settings import Settings
from .backend import Backend, SearchRequest
from .decode import ImageLimits


def register(sub: argparse._SubParsersAction) -> None:
    """Add the one-image ``detect`` subcommand (the ``digital-eye`` command registers
    :mod:`service.batch.commands`' ``detect`` instead, which runs this for one image)."""
    p = sub.add_parser("detect", help="find the face in one image")
    p.add_argument("image")
    add_detect_options(p)
    p.set_defaults(func=cmd_detect)


def add_detect_options(p: argparse.ArgumentParser) -> None:
    """The options of ``detect`` besides its image (shared with the batch form)."""
    p.add_argument("--model", default=None, help="model folder (default: the embedded model)")
    p.add_argument("--method", choices=METHODS, default=MIPOMDP)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--trace", action="store_true", help="include the fixation trace")
    p.add_argument("--seed", type=int, default=None)
    add_search_arguments(p)


def cmd_detect(args: argparse.Namespace) -> int:
    """Find the face in one image file and print it (or the whole result as JSON).

    The file is read by the service's decoder with the service's limits and formats
    (``DIGITAL_EYE_*`` settings), so the same bytes give the same answer as ``POST /v1/detect``.
    """
    path = Path(args.image)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    settings = Settings()
    backend = Backend.load(args.model or settings.model_dir or default_model_dir())
    options = search_options(args, seed=args.seed)
    options = dataclasses.replace(options, trace=bool(args.trace or args.json))
    result = backend.answer(path.read_bytes(), SearchRequest(args.method, options), ImageLimits.from_settings(settings)).result
    if args.json:
        d = asdict(result)
        if not args.trace:
            d.pop("fixations")
        print(json.dumps(d, indent=2))
        return 0
    _print_result(path.name, result, args.trace)
    return 0


def _print_result(name: str, result: SearchResult, trace: bool) -> None:
    w, h = result.image_size
    print(f"{name}: {w}x{h}, {result.method}, {result.n_fixations} fixations, {result.search_ms:.1f} ms")
    if not result.faces:
        print(f"  no face (P(no face) = {result.no_face_probability:.3f})")
    for f in result.faces:
        b = f.box
        print(f"  face at ({f.center[0]:.0f}, {f.center[1]:.0f}) cell {f.cell} p={f.probability:.3f} box x={b.x} y={b.y} w={b.w} h={b.h}")
    if trace:
        for fx in result.fixations:
            print(f"  #{fx.index} cell {fx.cell} detections={fx.detections} max_p={fx.max_probability:.3f} H={fx.entropy:.2f} t={fx.ms:.1f} ms")
