"""How well candidate cut scores separate the labelled cuts of clip sets from the other
frame transitions: the tracker's test before the sixth session (the mean absolute
difference of 32x18 thumbnails, reproduced here) and the Bhattacharyya distance between
grey-level histograms of area-averaged thumbnails, among them the tracker's test since
(:func:`~service.eye.cut_test.cut_signature`).

For each score: the threshold with the fewest errors (:func:`~service.track.evaluation.fit_cut_threshold`),
its missed cuts and false cuts, the largest score without a cut and the smallest at a cut.
A histogram is also compared against the previous frame decoded smaller (an 8x area
reduction, as the WebSocket decodes a late frame for its cut test), to see whether the
score depends on the resolution. It chose the tracker's cut test (docs/tracking.md,
"The cut test").

Example
-------
::

    OMP_NUM_THREADS=1 python scripts/cut_test_scores.py --data ../cache/clips-train ../cache/clips-train2 \\
        --json docs/results/cut_test_scores_train.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from service.commandline import command_line
from service.eye.cut_test import cut_score, cut_signature, grey_histogram
from service.track.clip_set import load_clips
from service.track.evaluation import clip_frames, fit_cut_threshold

HISTOGRAMS = {"histogram 64x36, 32 bins": ((64, 36), 32), "histogram 128x72, 32 bins": ((128, 72), 32)}
"""Name -> (thumbnail size (w, h), bins) of the histogram scores."""
REDUCED = 8
"""The smaller decode a histogram is also compared against."""
OLD = "thumbnail difference (the test before the sixth session)"
TRACKER = "the tracker's since: histogram 128x72, 32 bins, of a subsample"


def old_thumbnail(gray: np.ndarray) -> np.ndarray:
    """(18, 32) float32: the thumbnail of the cut test before the sixth session (a centred
    subsample leaving 8 pixels per thumbnail pixel, then area-averaged)."""
    h, w = gray.shape
    stride = max(1, min(h // (8 * 18), w // (8 * 32)))
    small = np.ascontiguousarray(gray[stride // 2::stride, stride // 2::stride]) if stride > 1 else gray
    return cv2.resize(small, (32, 18), interpolation=cv2.INTER_AREA).astype(np.float32)


def scores(roots: list[Path]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Every score of every transition of the clip sets, and whether it is a labelled cut."""
    out: dict[str, list[float]] = {OLD: [], TRACKER: [], f"{TRACKER}, previous frame at 1/{REDUCED}": []}
    for name in HISTOGRAMS:
        out[name] = []
        out[f"{name}, previous frame at 1/{REDUCED}"] = []
    cut: list[bool] = []
    for root in roots:
        for clip in load_clips(root):
            prev = None
            for labels, gray in zip(clip.labels, clip_frames(clip)):
                small = cv2.resize(gray, (gray.shape[1] // REDUCED, gray.shape[0] // REDUCED), interpolation=cv2.INTER_AREA)
                cur = {"thumb": old_thumbnail(gray), "sig": cut_signature(gray), "sig/r": cut_signature(small)}
                for name, (size, bins) in HISTOGRAMS.items():
                    cur[name], cur[name + "/r"] = grey_histogram(gray, size, bins), grey_histogram(small, size, bins)
                if prev is not None:
                    out[OLD].append(float(np.mean(np.abs(cur["thumb"] - prev["thumb"]))))
                    out[TRACKER].append(cut_score(cur["sig"], prev["sig"]))
                    out[f"{TRACKER}, previous frame at 1/{REDUCED}"].append(cut_score(cur["sig"], prev["sig/r"]))
                    for name in HISTOGRAMS:
                        out[name].append(cut_score(cur[name], prev[name]))
                        out[f"{name}, previous frame at 1/{REDUCED}"].append(cut_score(cur[name], prev[name + "/r"]))
                    cut.append(bool(labels["cut"]))
                prev = cur
    return {k: np.array(v) for k, v in out.items()}, np.array(cut, bool)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, nargs="+", required=True, help="clip sets (digital-eye clips)")
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args(argv)
    missing = [str(d) for d in args.data if not (d / "clips.json").is_file()]
    if missing:
        raise SystemExit(f"not a clip set (no clips.json): {', '.join(missing)}")
    values, cut = scores(args.data)
    result = {"command": command_line(argv, program="python scripts/cut_test_scores.py"),
              "transitions": int(len(cut)), "labelled_cuts": int(cut.sum()), "scores": {}}
    for name, v in values.items():
        t, errors = fit_cut_threshold(v, cut)
        result["scores"][name] = {"threshold": round(t, 4), "errors": errors, "missed_cuts": int(np.sum((v <= t) & cut)),
                                  "false_cuts": int(np.sum((v > t) & ~cut)),
                                  "max_without_cut": round(float(v[~cut].max()), 4),
                                  "min_at_cut": round(float(v[cut].min()), 4)}
        print(f"{name}: {result['scores'][name]}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
