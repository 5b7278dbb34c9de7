"""What decoding a tracked frame at the tracker's reduction saves on ``WS /v1/track``.

The WebSocket's blocking part per frame (:func:`service.api.track_routes.track_frame`:
decode the JPEG, then the tracker's step) for two trackers side by side on the same
frames, in one process, single-threaded: one decoding every frame in full (as before),
one at :meth:`~service.eye.tracking.FaceTracker.reduction` (1/2 at 720p unless a small
face is followed). Each clip's frames are read into memory first; the order of the two
alternates per frame. Writes the medians and means per mode, the ratio, and how often the
two trackers answered differently.

Example
-------
::

    OMP_NUM_THREADS=1 python scripts/track_decode_bench.py --clips ../cache/clips-train --model models/scenes-cnn \\
        --json docs/results/track_decode_cnn.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from service.api.track_routes import track_frame
from service.engine.backend import Backend
from service.engine.decode import ImageLimits
from service.engine.native_threads import limit_native_threads
from service.eye.grid import Grid, cell_distance
from service.eye.model import EyeModel
from service.eye.tracking import FaceTracker
from service.track.scoring import HIT_CELLS
from service.track.clip_set import load_clips


def run(clips: list, model_dir: str, progress: bool = True) -> dict:
    """Both decodes over every frame of ``clips``; per-frame records and a summary."""
    model = EyeModel.load(model_dir)
    backends = {"full": Backend(model, decode_reduced=False), "reduced": Backend(model)}
    limits = ImageLimits()
    records: dict[str, list[dict]] = {k: [] for k in backends}
    total = sum(len(c.frames) for c in clips)
    bar = tqdm(total=total, desc="track_frame", unit="frame", disable=not progress)
    for clip in clips:
        data = [Path(p).read_bytes() for p in clip.frames]
        trackers = {k: FaceTracker(b.model, b.model.detector.build()) for k, b in backends.items()}
        for k in backends:  # warm: one untimed frame each, then start the clip afresh
            track_frame(trackers[k], backends[k], data[0], limits, 0)
            trackers[k].reset()
        for i, frame in enumerate(data):
            order = ("full", "reduced") if i % 2 == 0 else ("reduced", "full")
            for k in order:
                t0 = time.perf_counter()
                ans = track_frame(trackers[k], backends[k], frame, limits, i)
                ms = (time.perf_counter() - t0) * 1000.0
                centers = [(f.center.x, f.center.y) for f in ans.faces]
                records[k].append({"clip": clip.name, "index": i, "mode": ans.mode, "ms": ms, "faces": centers,
                                   **hits(clip.labels[i], centers, ans.width, ans.height, backends[k].model.grid_size)})
            bar.update(1)
    bar.close()
    return {"records": records, "summary": summarize(records)}


def hits(labels: dict, centers: list, width: int, height: int, n: int) -> dict:
    """The frame's visible labelled faces and how many a reported centre hits (within
    :data:`~service.track.scoring.HIT_CELLS` cells, the tracking evaluation's rule)."""
    grid = Grid(width, height, n)
    visible = [f for f in labels["faces"] if f["visible"]]
    cells = [grid.cell_of(*c) for c in centers]
    hit = sum(any(cell_distance(grid.cell_of(*f["center"]), c) <= HIT_CELLS for c in cells) for f in visible)
    return {"visible": len(visible), "hits": hit}


def summarize(records: dict[str, list[dict]]) -> dict:
    """Median and mean ms per decode (all frames and per mode), their ratios, agreement."""
    out: dict = {}
    for k, recs in records.items():
        ms = np.array([r["ms"] for r in recs])
        modes = sorted({r["mode"] for r in recs})
        visible = sum(r["visible"] for r in recs)
        out[k] = {"frames": len(recs), "hit_rate": round(sum(r["hits"] for r in recs) / max(visible, 1), 4),
                  "median_ms": round(float(np.median(ms)), 3), "mean_ms": round(float(ms.mean()), 3),
                  "by_mode": {m: {"frames": sum(r["mode"] == m for r in recs),
                                  "median_ms": round(float(np.median([r["ms"] for r in recs if r["mode"] == m])), 3)}
                              for m in modes}}
    a, b = records["full"], records["reduced"]
    same_mode = sum(x["mode"] == y["mode"] for x, y in zip(a, b))
    same_faces = sum(len(x["faces"]) == len(y["faces"]) and all(
        abs(p[0] - q[0]) <= 8 and abs(p[1] - q[1]) <= 8 for p, q in zip(x["faces"], y["faces"])) for x, y in zip(a, b))
    out["ratios"] = {"reduced / full, median": round(out["reduced"]["median_ms"] / out["full"]["median_ms"], 3),
                     "reduced / full, mean": round(out["reduced"]["mean_ms"] / out["full"]["mean_ms"], 3)}
    out["agreement"] = {"same_mode": same_mode, "same_faces_within_8px": same_faces, "frames": len(a)}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clips", required=True, help="a clip set (digital-eye clips)")
    p.add_argument("--model", required=True)
    p.add_argument("--limit", type=int, default=None, help="first N clips")
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    limit_native_threads(1)
    clips = load_clips(args.clips)[: args.limit]
    out = run(clips, args.model)
    summary = {"command": "python scripts/track_decode_bench.py " + " ".join(argv or __import__("sys").argv[1:]),
               **out["summary"]}
    Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
