"""How well libfacedetection's CNN sees labelled clip faces when the frame is rendered at
several widths: the best score of a box whose centre lies within half a face side of the
labelled centre (0: no box there), per frame and width.

It asks whether a face the tracker misses could be found at the whole-frame glimpse's
resolution at all (at 720p the ``scenes-cnn`` glimpse is 533 px wide) or only finer
(docs/tracking.md, "Finer sweeps").

Example
-------
::

    OMP_NUM_THREADS=1 python scripts/face_scores_by_width.py --data ../cache/clips-train \\
        --frames clip0002:30 clip0002:36 clip0003:20 clip0003:25 clip0006:3 clip0006:8 clip0001:35 clip0004:20 \\
        --json docs/results/face_scores_by_width_train.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from service.eye.cnn import CnnSpec
from service.track.clip_set import load_clips

WIDTHS = (533, 640, 747, 853, 1280)
"""Rendered widths tried by default (533: the 720p glimpse of ``scenes-cnn``; 1280: full)."""


def best_score(boxes: np.ndarray, scores: np.ndarray, face: dict, scale: float) -> float:
    """The best score of a box ``(m, 4)`` (in rendered pixels) centred within half a face
    side of ``face``'s labelled centre (full-frame pixels); 0 if none."""
    cx, cy = face["center"]
    best = 0.0
    for (x, y, w, h), s in zip(boxes, scores):
        if abs((x + w / 2) / scale - cx) < face["size"] / 2 and abs((y + h / 2) / scale - cy) < face["size"] / 2:
            best = max(best, float(s))
    return best


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True, help="a clip set (digital-eye clips)")
    p.add_argument("--frames", nargs="+", required=True, help="CLIP:INDEX frames with a whole face in view")
    p.add_argument("--widths", type=int, nargs="+", default=list(WIDTHS))
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args(argv)
    clips = {c.name: c for c in load_clips(args.data)}
    detector = CnnSpec(confidence=0.0).build()
    rows = []
    for item in args.frames:
        name, _, index = item.partition(":")
        if name not in clips or not index.isdigit() or int(index) >= len(clips[name].frames):
            raise SystemExit(f"no frame {item!r} in {args.data} (CLIP:INDEX, e.g. clip0002:30)")
        clip, i = clips[name], int(index)
        faces = [f for f in clip.labels[i]["faces"] if f["visible"]]
        if not faces:
            raise SystemExit(f"frame {item} shows no whole face")
        gray = cv2.imread(str(clip.frames[i]), cv2.IMREAD_GRAYSCALE)
        height, width = gray.shape
        scores = {}
        for w in args.widths:
            scale = w / width
            small = cv2.resize(gray, (w, round(height * scale)), interpolation=cv2.INTER_AREA)
            boxes, s = detector.detect_scored(small)
            scores[str(w)] = round(best_score(boxes, s, faces[0], scale), 3)
        rows.append({"frame": item, "face_px": round(faces[0]["size"], 1), "scores": scores})
        print(item, f"face {faces[0]['size']:.0f} px", " ".join(f"{w}:{v:.2f}" for w, v in scores.items()))
    args.json.write_text(json.dumps({"command": "python scripts/face_scores_by_width.py "
                                     + " ".join(argv if argv is not None else sys.argv[1:]),
                                     "widths": args.widths, "frames": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
