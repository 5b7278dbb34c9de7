"""Where the tracker's time goes: its frames from ``evaluate-track --frames-json`` runs
grouped by what the step did (its mode), whether the frame starts a scene (the first frame
or a labelled cut) and whether a whole face is in view, each group's share of the
tracker's time, and its mean cost beside the per-frame eye's on the same frames.

The runs must have both ``track`` and ``eye`` (``--methods track eye``).

Example
-------
::

    OMP_NUM_THREADS=1 digital-eye evaluate-track --data ../cache/clips-train --detector cnn --model models/scenes-cnn \\
        --dynamics docs/results/track_dynamics_cnn_cuts.json --methods track eye --json ../cache/base_train.json \\
        --frames-json ../cache/base_train.frames.json --quiet
    python scripts/track_time_shares.py --frames ../cache/base_train.frames.json --json docs/results/track_time_shares_cnn_train.json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

from service.commandline import command_line, relative_path
from service.track.scoring import HIT_CELLS


def shares(frames: list[dict]) -> dict:
    """Groups of tracked frames with their counts, costs and hits.

    Parameters
    ----------
    frames : list of dict
        ``{"track": [record, ...], "eye": [record, ...]}`` of one or more ``--frames-json``
        files, the same frames in the same order (a record: ``clip``, ``index``, ``ms``,
        ``error`` (None without a whole face), ``mode``, ``cut``).

    Returns
    -------
    dict
        ``{"frames", "track_over_eye", "groups": [{"mode", "scene", "face", "frames",
        "track_ms", "eye_ms", "share_of_track_time", "hits", "faces"}, ...]}``.
    """
    track, eye = [], []
    for run in frames:
        if len(run["track"]) != len(run["eye"]):
            raise ValueError("the runs' track and eye records differ in number")
        track += run["track"]
        eye += run["eye"]
    groups: dict[tuple, list] = defaultdict(lambda: [0, 0.0, 0.0, 0, 0])
    for t, e in zip(track, eye):
        if (t["clip"], t["index"]) != (e["clip"], e["index"]):
            raise ValueError(f"track and eye records are not the same frames ({t['clip']} {t['index']})")
        face = t["error"] is not None
        key = (t["mode"], "new" if t["index"] == 0 or t["cut"] else "continued", "face" if face else "no face")
        g = groups[key]
        g[0] += 1
        g[1] += t["ms"]
        g[2] += e["ms"]
        g[3] += bool(face and t["error"] <= HIT_CELLS)
        g[4] += face
    total_t = sum(t["ms"] for t in track)
    total_e = sum(e["ms"] for e in eye)
    rows = [{"mode": k[0], "scene": k[1], "face": k[2], "frames": g[0], "track_ms": round(g[1] / g[0], 2),
             "eye_ms": round(g[2] / g[0], 2), "share_of_track_time": round(g[1] / total_t, 4), "hits": g[3], "faces": g[4]}
            for k, g in sorted(groups.items())]
    return {"frames": len(track), "track_over_eye": round(total_t / total_e, 4), "groups": rows}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=Path, nargs="+", required=True, help="evaluate-track --frames-json files (track and eye)")
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        runs = [json.loads(path.read_text())["frames"] for path in args.frames]
        out = shares(runs)
    except (OSError, ValueError, KeyError) as e:
        print(f"track_time_shares: {e!r}" if isinstance(e, KeyError) else f"track_time_shares: {e}", file=sys.stderr)
        return 2
    out = {"command": command_line(argv, program="python scripts/track_time_shares.py"), "runs": [relative_path(f) for f in args.frames], **out}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{out['frames']} frames, tracker / eye mean time {out['track_over_eye']}")
    for g in out["groups"]:
        print(f"  {g['mode']:9s} {g['scene']:9s} {g['face']:7s} {g['frames']:5d} frames  track {g['track_ms']:6.1f} ms  "
              f"eye {g['eye_ms']:5.1f} ms  share {g['share_of_track_time']:.3f}  hits {g['hits']}/{g['faces']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
