"""Does the replay reproduce the real search? (issue 10, item 3)

Runs the real foveated search (decode, fovea, detector, belief, policy: the engine's
:class:`~service.engine.backend.Backend`, as ``evaluate`` does) on recorded images and the
same search replayed from their recording (:func:`service.train.replay_search.replay_search`), and
counts the images where the fixation sequence and the MAP cell agree::

    OMP_NUM_THREADS=1 nice -n 19 python scripts/replay_check.py --data ../shared/datasets/genki_szsl \
        --model models/genki-haar/folds/fold-0 --recording ../cache/replay/fold0-heldout.npz --n 100 \
        --kernel toolbox --json ../cache/replay/check-toolbox.json

``--kernel`` is ``toolbox`` (the heuristic) or a kernel ``.npz``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.commandline import command_line  # noqa: E402
from service.engine.backend import Backend, SearchRequest  # noqa: E402
from service.eye.grid import Grid, cell_distance  # noqa: E402
from service.eye.kernel import RadialKernel  # noqa: E402
from service.eye.model import EyeModel  # noqa: E402
from service.eye.results import SearchOptions  # noqa: E402
from service.fit.dataset import load_dataset  # noqa: E402
from service.train.recorder import Recording  # noqa: E402
from service.train.replay_search import replay_search  # noqa: E402


def load_kernel(name: str, n: int) -> RadialKernel:
    return RadialKernel.toolbox_heuristic(n) if name == "toolbox" else RadialKernel.load(name)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--model", required=True, help="the fold model the recording was made with")
    p.add_argument("--recording", nargs="+", required=True)
    p.add_argument("--n", type=int, default=0, help="the first N recorded images (0 = all)")
    p.add_argument("--kernel", default="toolbox")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    model = EyeModel.load(args.model)
    rec = Recording.concatenate([Recording.load(r) for r in args.recording])
    if rec.model_version != model.version:
        raise SystemExit(f"recording made with model {rec.model_version}, not {model.version}")
    kernel = load_kernel(args.kernel, model.grid_size)
    backend = Backend(model.with_kernel(kernel))
    by_name = {it.name: it for it in load_dataset(args.data)}
    options = SearchOptions(trace=True)
    request = SearchRequest(options=options)
    m = rec.n_images if not args.n else min(args.n, rec.n_images)
    same_fix = same_cell = 0
    real_err, replay_err, real_fix, replay_fix = [], [], [], []
    t0 = time.perf_counter()
    for i in tqdm(range(m), desc="real vs replay", unit="img"):
        it = by_name[rec.names[i]]
        decoded = backend.decode(it.path.read_bytes(), request)
        res = backend.search(decoded, request)
        truth = Grid(res.image_size[0], res.image_size[1], model.grid_size).cell_of(it.cx, it.cy)
        out = replay_search(rec.symbols[i], int(rec.targets[i]), model.observation, kernel, options, model.no_face_prior)
        cells = tuple(f.cell for f in res.fixations)
        same_fix += cells == out.fixations
        same_cell += tuple(res.map_cell) == out.map_cell
        real_err.append(cell_distance(res.map_cell, truth))
        replay_err.append(out.grid_error)
        real_fix.append(res.n_fixations)
        replay_fix.append(len(out.fixations))
    summary = {
        "command": command_line(program="OMP_NUM_THREADS=1 python scripts/replay_check.py"),
        "kernel": args.kernel,
        "n": m,
        "same_fixations": same_fix,
        "same_map_cell": same_cell,
        "real": {"mean_grid_error": float(np.mean(real_err)), "mean_fixations": float(np.mean(real_fix))},
        "replay": {"mean_grid_error": float(np.mean(replay_err)), "mean_fixations": float(np.mean(replay_fix))},
        "seconds": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(summary, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
