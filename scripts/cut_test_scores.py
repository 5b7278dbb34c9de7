"""How well candidate cut scores separate the labelled cuts of clip sets from the other
frame transitions: the tracker's own (the mean absolute difference of 32x18 thumbnails) and
the Bhattacharyya distance between grey-level histograms of area-averaged thumbnails.

For each score: the threshold with the fewest errors (:func:`~service.track.evaluation.fit_cut_threshold`),
its missed cuts and false cuts, the largest score without a cut and the smallest at a cut.
A histogram is also compared against the previous frame decoded smaller (an 8x area
reduction, as the WebSocket decodes a late frame for its cut test), to see whether the
score depends on the resolution. A measurement for docs/tracking.md ("Not done"); the
tracker's cut test is not changed by it.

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

from service.eye.track_search import thumbnail
from service.track.clip_set import load_clips
from service.track.evaluation import clip_frames, fit_cut_threshold

HISTOGRAMS = {"histogram 64x36, 32 bins": ((64, 36), 32), "histogram 128x72, 32 bins": ((128, 72), 32)}
"""Name -> (thumbnail size (w, h), bins) of the histogram scores."""
REDUCED = 8
"""The smaller decode a histogram is also compared against."""


def histogram(gray: np.ndarray, size: tuple[int, int], bins: int) -> np.ndarray:
    """(bins,) float32: the grey-level histogram (sums to 1) of ``gray`` area-averaged to ``size``."""
    thumb = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    h = cv2.calcHist([thumb], [0], None, [bins], [0, 256]).ravel()
    return (h / h.sum()).astype(np.float32)


def scores(roots: list[Path]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Every score of every transition of the clip sets, and whether it is a labelled cut."""
    out: dict[str, list[float]] = {"thumbnail difference (the tracker's)": []}
    for name in HISTOGRAMS:
        out[name] = []
        out[f"{name}, previous frame at 1/{REDUCED}"] = []
    cut: list[bool] = []
    for root in roots:
        for clip in load_clips(root):
            prev = None
            for labels, gray in zip(clip.labels, clip_frames(clip)):
                small = cv2.resize(gray, (gray.shape[1] // REDUCED, gray.shape[0] // REDUCED), interpolation=cv2.INTER_AREA)
                cur = {"thumb": thumbnail(gray)}
                for name, (size, bins) in HISTOGRAMS.items():
                    cur[name], cur[name + "/r"] = histogram(gray, size, bins), histogram(small, size, bins)
                if prev is not None:
                    out["thumbnail difference (the tracker's)"].append(float(np.mean(np.abs(cur["thumb"] - prev["thumb"]))))
                    for name in HISTOGRAMS:
                        out[name].append(cv2.compareHist(cur[name], prev[name], cv2.HISTCMP_BHATTACHARYYA))
                        out[f"{name}, previous frame at 1/{REDUCED}"].append(
                            cv2.compareHist(cur[name], prev[name + "/r"], cv2.HISTCMP_BHATTACHARYYA))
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
    result = {"command": "python scripts/cut_test_scores.py " + " ".join(argv if argv is not None else sys.argv[1:]),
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
