"""``digital-eye scenes``: write a labelled set of large synthetic scenes (see :mod:`.scenes`)::

    digital-eye scenes --out ../scenes/test-1080p --size 1920x1080 --n 200 --seed 1 \\
        --faces ../shared/datasets/genki_szsl --split test
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..commandline import command_line, parse_size, relative_path
from ..fit.dataset import load_dataset
from .scenes import SPLITS, SceneOptions, generate_scenes

DEFAULT_FACES = "../shared/datasets/genki_szsl"
"""The face dataset, beside the repository (``../shared/datasets/README.md``)."""


def cmd_scenes(args: argparse.Namespace) -> int:
    """Parse the options, read the face dataset, write the scenes and say where they went."""
    width, height = parse_size(args.size)
    options = SceneOptions(width=width, height=height, n=args.n, seed=args.seed, split=args.split,
                           min_face=args.min_face, max_face=args.max_face, quality=args.quality)
    faces = load_dataset(args.faces)
    t0 = time.perf_counter()
    scenes = generate_scenes(faces, options, args.out, force=args.force, progress=not args.quiet,
                             command=command_line(), faces_root=relative_path(args.faces))
    lo, hi = options.face_range
    print(f"wrote {len(scenes)} scenes of {width}x{height} (faces {lo:.0f}-{hi:.0f} px, split {args.split}) "
          f"to {args.out} in {time.perf_counter() - t0:.1f} s")
    return 0


def register(subparsers) -> None:
    """Add ``scenes`` to an argparse ``subparsers`` object."""
    d = SceneOptions()
    p = subparsers.add_parser("scenes", help="write large synthetic scenes with one labelled face each",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="output folder (must be empty unless --force)")
    p.add_argument("--size", default=f"{d.width}x{d.height}", help="frame WIDTHxHEIGHT (default %(default)s)")
    p.add_argument("--n", type=int, default=d.n, help="number of scenes (default %(default)s)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--faces", default=DEFAULT_FACES, help="face dataset folder (default %(default)s)")
    p.add_argument("--split", choices=SPLITS, default=d.split,
                   help="faces held out of the fold-0 models (test), the others (train), or all")
    p.add_argument("--min-face", type=float, default=d.min_face, help="smallest face side, px (default %(default)s)")
    p.add_argument("--max-face", type=float, default=None, help="largest face side, px (default: short side / 3)")
    p.add_argument("--quality", type=int, default=d.quality, help="JPEG quality (default %(default)s)")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_scenes)
