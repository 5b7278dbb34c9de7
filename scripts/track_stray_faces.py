"""Where the tracker's faces go with ``max_faces`` > 1: per frame, by whole faces in view.

Runs the tracker (``track``) and the per-frame eye (``eye``) of ``evaluate-track`` over a
clip set and counts, for frames with 0, 1 and 2 whole faces in view: the frames, the faces
hit (the project's hit rule, :mod:`service.track.scoring`), how many faces were reported,
and the *strays*: reported faces farther than the hit radius from every face in view, whole
or partly visible. Also the hits per tracker mode.

Example
-------
::

    OMP_NUM_THREADS=1 python scripts/track_stray_faces.py --data ../cache/clips-train-group --model models/scenes-cnn \\
        --dynamics docs/results/track_dynamics_cnn.json --max-faces 2 --json docs/results/track_stray_faces_train_group.json
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import cv2
from tqdm import tqdm

from service.engine.backend import Backend
from service.eye.grid import Grid
from service.track.clip_set import load_clips
from service.track.methods import FrameMethod, tracker_options
from service.track.scoring import HIT_CELLS, cell_distance, score_frame


def count(data: Path, backend: Backend, dynamics: Path, max_faces: int) -> dict[str, dict[str, int]]:
    """``{method: {counter: value}}`` for ``track`` and ``eye`` (see the module docstring)."""
    options = tracker_options(dynamics, max_faces=max_faces)
    clips = load_clips(data)
    frames = {c.name: [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in c.frames] for c in clips}
    out = {}
    for method in ("track", "eye"):
        fm = FrameMethod(method, backend, options)
        c: collections.Counter = collections.Counter()
        for clip in tqdm(clips, desc=method, unit="clip"):
            fm.reset()
            for gray, labels in zip(frames[clip.name], clip.labels):
                answer = fm(gray)
                grid = Grid(gray.shape[1], gray.shape[0], backend.model.grid_size)
                whole = sum(f["visible"] for f in labels["faces"])
                near = [grid.cell_of(*f["center"]) for f in labels["faces"] if f["visible"] or f["partial"]]
                hits = score_frame(grid, labels, answer).hits
                strays = 0
                for tf in answer.faces:
                    cell = grid.cell_of(*tf.face.center)
                    strays += not near or min(cell_distance(cell, n) for n in near) > HIT_CELLS
                k = f"{whole}_whole"
                c[f"frames_{k}"] += 1
                c[f"hits_{k}"] += hits
                c[f"strays_{k}"] += strays
                c[f"reported_{len(answer.faces)}_{k}"] += 1
                c[f"hits_{answer.mode}_{k}"] += hits
                c[f"frames_{answer.mode}_{k}"] += 1
        out[method] = dict(sorted(c.items()))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True, help="a clip set (digital-eye clips)")
    p.add_argument("--model", type=Path, required=True, help="the CNN's model folder")
    p.add_argument("--dynamics", type=Path, required=True, help="a select-dynamics JSON")
    p.add_argument("--max-faces", type=int, default=2)
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args(argv)
    counts = count(args.data, Backend.load(args.model), args.dynamics, args.max_faces)
    result = {"command": "python scripts/track_stray_faces.py " + " ".join(argv if argv is not None else sys.argv[1:]),
              "max_faces": args.max_faces, "methods": counts}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
