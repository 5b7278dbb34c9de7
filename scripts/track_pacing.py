"""Whether a frame costs more when frames arrive at a video's pace than back to back.

``WS /v1/track``'s server spent 15-17 ms on a tracked frame where the same blocking part
(:func:`service.api.track_routes.track_frame`: decode, then the tracker's step) took
9.7 ms in a loop in one process (docs/tracking.md). Releasing the GIL during the CNN did
not close the gap. The hypothesis tested here: the process idles between frames at
30 frames/s, and a frame after an idle gap runs slower (the machine's caches and clocks
are not the loop's). The same clip's JPEGs go through a WebSocket tracker (the
service's stream options) in one process, single-threaded, alternately back to back and
paced at ``--fps`` (sleeping until the next frame is due), ``--rounds`` times each. It
writes the median ms per mode of each pass, and the paired differences of the tracked
frames' medians.

Example
-------
::

    OMP_NUM_THREADS=1 python scripts/track_pacing.py --frames ../cache/clips-train/clip0002 --model models/scenes-cnn \\
        --json docs/results/track_pacing_cnn.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from tqdm import tqdm

from service.api.track_routes import new_tracker, track_frame
from service.commandline import command_line
from service.engine.backend import Backend
from service.engine.decode import ImageLimits


def one_pass(backend: Backend, frames: list[bytes], period: float, repeats: int) -> dict[str, dict]:
    """The clip ``repeats`` times through a fresh stream tracker, a frame every ``period``
    seconds (0: back to back); per mode, the frames and their median ms."""
    tracker, limits = new_tracker(backend, 1), ImageLimits()
    ms: dict[str, list[float]] = {}
    due = time.perf_counter()
    for _ in range(repeats):
        for i, data in enumerate(frames):
            if period:
                wait = due - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                due = max(due + period, time.perf_counter())
            frame = track_frame(tracker, backend, data, limits, i)
            ms.setdefault(frame.mode or "skipped", []).append(frame.ms)
    return {m: {"frames": len(v), "median_ms": round(statistics.median(v), 3)} for m, v in sorted(ms.items())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", required=True, help="a clip folder of JPEG frames (digital-eye clips)")
    p.add_argument("--model", required=True)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--repeats", type=int, default=3, help="times the clip goes through one tracker per pass")
    p.add_argument("--rounds", type=int, default=4, help="pairs of passes (back to back, then paced)")
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    files = sorted(Path(args.frames).glob("*.jpg"))
    if not files:
        p.error(f"no .jpg frames in {args.frames}")
    frames = [f.read_bytes() for f in files]
    backend = Backend.load(args.model)
    one_pass(backend, frames[:5], 0.0, 1)  # warm: detector built, plans computed
    rounds = []
    for r in tqdm(range(args.rounds), desc="rounds", unit="pair"):
        rounds.append({"round": r + 1, "back_to_back": one_pass(backend, frames, 0.0, args.repeats),
                       "paced": one_pass(backend, frames, 1.0 / args.fps, args.repeats)})
    diffs = [x["paced"]["track"]["median_ms"] - x["back_to_back"]["track"]["median_ms"]
             for x in rounds if "track" in x["paced"] and "track" in x["back_to_back"]]
    out = {"command": command_line(argv, program="python scripts/track_pacing.py"),
           "frames": args.frames, "model": args.model, "fps": args.fps, "repeats": args.repeats, "rounds": rounds,
           "tracked_median_paced_minus_back_to_back_ms": [round(d, 3) for d in diffs]}
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out["tracked_median_paced_minus_back_to_back_ms"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
