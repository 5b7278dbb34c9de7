"""MediaPipe's face detector on a clip set, frame by frame: an anchor for issue 12.

Writes ``digital-eye track``'s JSON, one ``<clip>.json`` per clip, so that
``digital-eye score-track`` scores it with the project's own rules. Each frame is read and
converted to RGB untimed; ``ms`` is ``FaceDetection.process`` alone, after one untimed
warm-up frame (as ``evaluate-track`` times its methods from the decoded pixels). MediaPipe's
legacy face detection has no tracking: every frame is detected anew. Its models are
BlazeFace on a 128 x 128 (short range, ``--model short``) or 192 x 192 (full range,
``--model full``) rendering of the whole frame.

MediaPipe needs ``opencv-contrib-python``, which would replace the project's
``opencv-python-headless`` (both install ``cv2``), so it runs in an environment of its own,
pinned to one core. This file imports nothing of the project's. The 0.10.14 wheel has the
detector models inside it; the newest, 1.4.0, has only the Tasks API, whose models are
downloaded at run time (the versions between were not checked).

Example
-------
::

    python -m venv ../venv-mp && ../venv-mp/bin/pip install "mediapipe==0.10.14" tqdm
    taskset -c 0 ../venv-mp/bin/python scripts/mediapipe_anchor.py --data ../cache/clips-test --model full \\
        --out ../cache/mediapipe-full-test
    digital-eye score-track --data ../cache/clips-test --answers ../cache/mediapipe-full-test \\
        --name mediapipe-full --json docs/results/track_anchor_mediapipe_full.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import mediapipe as mp
from tqdm import tqdm

MODELS = {"short": 0, "full": 1}
"""``--model`` -> MediaPipe's ``model_selection``."""


def faces_of(result, width: int, height: int) -> list[dict]:
    """MediaPipe's detections as ``track``'s faces: ``box`` and ``center`` in pixels, the
    detector's score as ``probability``, no identities (``track_id`` 0)."""
    out = []
    for d in result.detections or ():
        b = d.location_data.relative_bounding_box
        x, y, w, h = b.xmin * width, b.ymin * height, b.width * width, b.height * height
        out.append({"box": [round(x), round(y), round(w), round(h)], "center": [round(x + w / 2, 2), round(y + h / 2, 2)],
                    "probability": round(float(d.score[0]), 6), "track_id": 0})
    return sorted(out, key=lambda f: -f["probability"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True, help="a clip set (digital-eye clips)")
    p.add_argument("--out", type=Path, required=True, help="folder for the <clip>.json answers")
    p.add_argument("--model", choices=sorted(MODELS), default="full")
    p.add_argument("--min-confidence", type=float, default=0.5, help="MediaPipe's min_detection_confidence")
    args = p.parse_args(argv)
    clips = sorted(d for d in args.data.iterdir() if (d / "labels.json").is_file()) if args.data.is_dir() else []
    if not clips:
        raise SystemExit(f"no clips (folders with labels.json) in {args.data}")
    args.out.mkdir(parents=True, exist_ok=True)
    detector = mp.solutions.face_detection.FaceDetection(model_selection=MODELS[args.model],
                                                         min_detection_confidence=args.min_confidence)
    command = "python scripts/mediapipe_anchor.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for clip in tqdm(clips, desc="clips", unit="clip"):
        labels = json.loads((clip / "labels.json").read_text())["frames"]
        frames = []
        for i, lab in enumerate(labels):
            bgr = cv2.imread(str(clip / lab["file"]))
            if bgr is None:
                raise SystemExit(f"cannot read {clip / lab['file']}")
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            if i == 0:
                detector.process(rgb)  # warm-up, untimed
            t0 = time.perf_counter()
            result = detector.process(rgb)
            ms = (time.perf_counter() - t0) * 1000.0
            frames.append({"index": i, "ms": round(ms, 3), "faces": faces_of(result, rgb.shape[1], rgb.shape[0])})
        times = sorted(f["ms"] for f in frames)
        (args.out / f"{clip.name}.json").write_text(json.dumps({
            "n_frames": len(frames), "method": f"mediapipe-{args.model}", "mean_ms": round(sum(times) / len(times), 3),
            "median_ms": times[len(times) // 2], "detector": f"mediapipe {mp.__version__} {args.model} range",
            "command": command, "frames": frames}) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
