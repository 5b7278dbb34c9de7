"""Several clip sets' runs of ``compare-looks`` (or ``evaluate-track``) pooled into one row
per method: hit rate over all visible faces, mean milliseconds over all frames, cuts
re-acquired within 3 frames and face-free false positives as counts, and each method's time
as a ratio of the per-frame eye's and the full scan's pooled means.

Each set's summary is un-pooled from its own fields (a rate times its denominator), so
runs made separately on several sets can be decided on together, as the decision rules of
docs/tracking.md are written.

Example
-------
::

    python scripts/pool_track_runs.py --runs docs/results/track_verify_score_cnn_train{,2,3,4,5}.json \\
        --json docs/results/track_verify_score_cnn_train_pooled.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from service.commandline import command_line, relative_path

FIXED = ("eye", "full")
"""The per-frame methods every run has beside its variants (or its tracker)."""


def methods_of(run: dict) -> dict[str, dict]:
    """``{name: summary}`` of one JSON: a ``compare-looks`` run's variants and its per-frame
    methods, or an ``evaluate-track`` run's ``methods``."""
    if "variants" in run:
        return {**run["variants"], **{k: v for k, v in run.items() if k in FIXED or k.startswith("eye, ")}}
    if "methods" in run:
        return dict(run["methods"])
    raise ValueError("not a compare-looks or evaluate-track JSON (no 'variants' or 'methods')")


def pool(runs: list[dict]) -> dict[str, dict]:
    """Each method's pooled counts and rates over ``runs`` (only methods every run has).

    Returns
    -------
    dict
        ``{name: {"frames", "visible_faces", "hits", "hit_rate", "mean_ms", "cuts",
        "reacquired_within_3", "face_free_frames", "false_positives"}}`` and, when the runs
        have them, ``"x_eye"`` and ``"x_full"`` (mean time over the per-frame eye's / full scan's).
    """
    per_run = [methods_of(r) for r in runs]
    names = [n for n in per_run[0] if all(n in m for m in per_run)]
    out: dict[str, dict] = {}
    for name in names:
        rows = [m[name] for m in per_run]
        frames = sum(r["frames"] for r in rows)
        faces = sum(r["visible_faces"] for r in rows)
        hits = sum(round(r["hit_rate"] * r["visible_faces"]) for r in rows)
        cuts = sum(r["cuts"] for r in rows)
        within = sum(round(r["reacquired_within_3"] * r["cuts"]) for r in rows if r["cuts"])
        free = sum(r["face_free_frames"] for r in rows)
        fps = sum(round(r["false_positive_rate"] * r["face_free_frames"]) for r in rows if r["face_free_frames"])
        out[name] = {
            "frames": frames, "visible_faces": faces, "hits": hits, "hit_rate": round(hits / max(faces, 1), 4),
            "mean_ms": round(sum(r["mean_ms"] * r["frames"] for r in rows) / max(frames, 1), 3),
            "cuts": cuts, "reacquired_within_3": within, "face_free_frames": free, "false_positives": fps,
        }
    for name, row in out.items():
        for base, key in (("eye", "x_eye"), ("full", "x_full")):
            if base in out and out[base]["mean_ms"] > 0:
                row[key] = round(row["mean_ms"] / out[base]["mean_ms"], 4)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=Path, nargs="+", required=True, help="compare-looks or evaluate-track JSONs")
    p.add_argument("--json", type=Path, required=True, help="where to write the pooled rows")
    args = p.parse_args(argv)
    try:
        runs = [json.loads(path.read_text()) for path in args.runs]
        pooled = pool(runs)
    except (OSError, ValueError, KeyError) as e:
        print(f"pool_track_runs: {e}", file=sys.stderr)
        return 2
    out = {"command": command_line(argv, program="python scripts/pool_track_runs.py"), "runs": [relative_path(r) for r in args.runs], "methods": pooled}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    for name, row in pooled.items():
        ratios = "".join(f"  {k} {row[k]}" for k in ("x_eye", "x_full") if k in row)
        print(f"{name}: hit {row['hit_rate']} ({row['hits']}/{row['visible_faces']})  mean {row['mean_ms']} ms{ratios}  "
              f"cuts {row['reacquired_within_3']}/{row['cuts']}  FP {row['false_positives']}/{row['face_free_frames']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
