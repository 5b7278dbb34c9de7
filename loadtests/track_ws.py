"""A tracking scenario: one client streams a video's frames to ``WS /v1/track`` at a fixed
frame rate, on one worker, and counts what comes back.

The frames are a clip's JPEGs (``digital-eye clips``, e.g. ``../cache/clips-test/clip0001``),
read into memory and sent in name order (cycled) at ``--fps`` for ``--seconds``. Every
frame must get exactly one answer: processed (with faces) or ``skipped`` with a reason
(``late`` when the server cannot keep up). Reported: frames sent, answered, processed and
skipped by reason, the processed frame rate, and the latency from sending a frame to its
answer (processed frames). A clip with its labels (``labels.json``) is also scored on every
frame sent, a skipped frame as no face (``labelled``: hit rate, false positives on face-free
frames; :func:`service.track.external.score_stream`).

Example
-------
::

    python loadtests/track_ws.py --frames ../cache/clips-test/clip0001 --detector cnn \\
        --model models/scenes-cnn --fps 30 --seconds 20

Writes ``loadtests/results/<tag>_summary.json`` (``--tag`` defaults to ``track_ws``). Bounded
by ``--seconds``; traffic to 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import RESULTS, Server, machine_info, percentiles, write_json  # noqa: E402

from service.track.clip_set import LABELS, load_clip  # noqa: E402
from service.track.external import score_stream  # noqa: E402

LABELLED = ("visible_faces", "hit_rate", "mean_grid_error", "face_free_frames", "false_positive_rate")
"""What ``labelled`` keeps of the stream's score (its times are the server's, already reported)."""


async def stream(url: str, frames: list[bytes], fps: float, seconds: float) -> tuple[dict[int, dict], dict]:
    """Send frames at ``fps`` for ``seconds``, read every answer; the answers by frame index,
    and the counts and latencies."""
    import websockets

    sent_at: dict[int, float] = {}
    answers: dict[int, dict] = {}
    async with websockets.connect(url, max_size=None) as ws:

        async def read() -> None:
            while len(answers) < len(sent_at) or not done.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 30)
                except asyncio.TimeoutError:
                    return
                a = json.loads(msg)
                a["latency_ms"] = (time.perf_counter() - sent_at[a["index"]]) * 1000.0
                answers[a["index"]] = a

        done = asyncio.Event()
        reader = asyncio.create_task(read())
        t0 = time.perf_counter()
        i = 0
        while time.perf_counter() - t0 < seconds:
            due = t0 + i / fps
            await asyncio.sleep(max(0.0, due - time.perf_counter()))
            sent_at[i] = time.perf_counter()
            await ws.send(frames[i % len(frames)])
            i += 1
        done.set()
        await asyncio.wait_for(reader, 60)
        elapsed = time.perf_counter() - t0
    processed = [a for a in answers.values() if not a["skipped"]]
    return answers, {
        "sent": len(sent_at),
        "answered": len(answers),
        "unanswered": len(sent_at) - len(answers),
        "processed": len(processed),
        "skipped": dict(Counter(a["reason"] for a in answers.values() if a["skipped"])),
        "processed_fps": round(len(processed) / elapsed, 2),
        "modes": dict(Counter(a["mode"] for a in processed)),
        "server_ms_by_mode": {m: percentiles([a["ms"] for a in processed if a["mode"] == m])
                              for m in sorted({a["mode"] for a in processed})},
        "latency_ms": percentiles([a["latency_ms"] for a in processed]),
        "server_ms": percentiles([a["ms"] for a in processed]),
        "frames_with_faces": sum(bool(a["faces"]) for a in processed),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=Path, required=True, help="a folder of JPEG frames (a clip)")
    p.add_argument("--detector", default="cnn")
    p.add_argument("--model", type=Path, default=None, help="the detector's model folder")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--threads", type=int, default=1, help="search threads of the worker (default 1)")
    p.add_argument("--omp-threads", type=int, default=None,
                   help="the worker's OpenMP/BLAS threads per search thread (DIGITAL_EYE_NATIVE_THREADS; "
                   "0: the libraries' default, one per core); default: the service's (1)")
    p.add_argument("--queue-frames", type=int, default=None,
                   help="frames that may wait while one is tracked (DIGITAL_EYE_TRACK_QUEUE_FRAMES); default: the service's")
    p.add_argument("--max-faces", type=int, default=1, help="faces to follow (the handshake's max_faces, default 1)")
    p.add_argument("--look-every", type=int, default=None, help="the handshake's look_every (default: none sent, the server's own for the detector)")
    p.add_argument("--sweeps", choices=("model", "finer"), default=None,
                   help="the server's sweeps while no face is followed (DIGITAL_EYE_TRACK_SWEEPS); default: the service's")
    p.add_argument("--reacquire", choices=("same_frame", "next_frame"), default=None,
                   help="the server's search for a lost face (DIGITAL_EYE_TRACK_REACQUIRE); default: the service's")
    p.add_argument("--scan-scale", type=float, default=None,
                   help="the server's scan of a new scene (DIGITAL_EYE_TRACK_SCAN_SCALE; 0: none); default: the service's")
    p.add_argument("--tag", default="track_ws")
    args = p.parse_args(argv)
    files = sorted(args.frames.glob("*.jpg"))
    frames = [f.read_bytes() for f in files]
    if not frames:
        raise SystemExit(f"no JPEG frames in {args.frames}")
    env = {"DIGITAL_EYE_DEFAULT_DETECTOR": args.detector, "DIGITAL_EYE_THREADS": str(args.threads),
           "DIGITAL_EYE_DETECTORS": args.detector}
    if args.omp_threads is not None:
        env["DIGITAL_EYE_NATIVE_THREADS"] = str(args.omp_threads)
    if args.queue_frames is not None:
        env["DIGITAL_EYE_TRACK_QUEUE_FRAMES"] = str(args.queue_frames)
    if args.sweeps is not None:
        env["DIGITAL_EYE_TRACK_SWEEPS"] = args.sweeps
    if args.reacquire is not None:
        env["DIGITAL_EYE_TRACK_REACQUIRE"] = args.reacquire
    if args.scan_scale is not None:
        env["DIGITAL_EYE_TRACK_SCAN_SCALE"] = str(args.scan_scale)
    if args.model is not None:
        env["DIGITAL_EYE_MODEL_DIR" if args.detector == "haar" else f"DIGITAL_EYE_{args.detector.upper()}_MODEL_DIR"] = str(args.model.resolve())
    with Server(workers=1, env=env) as server:
        url = server.base.replace("http://", "ws://") + f"/v1/track?detector={args.detector}&max_faces={args.max_faces}"
        if args.look_every is not None:
            url += f"&look_every={args.look_every}"
        answers, result = asyncio.run(stream(url, frames, args.fps, args.seconds))
    if (args.frames / LABELS).is_file():
        clip = load_clip(args.frames)
        if [f.name for f in clip.frames] != [f.name for f in files]:
            raise SystemExit(f"{args.frames}: its {LABELS} does not label the JPEGs sent, in name order")
        scored = score_stream(clip, answers, result["sent"])
        result["labelled"] = {k: scored[k] for k in LABELLED}
    summary = {"command": "python loadtests/track_ws.py " + " ".join(argv if argv is not None else sys.argv[1:]),
               "frames": len(frames), "fps": args.fps, "seconds": args.seconds, "detector": args.detector,
               "threads": args.threads, "omp_threads": args.omp_threads, "queue_frames": args.queue_frames,
               "sweeps": args.sweeps, "reacquire": args.reacquire,
               "scan_scale": args.scan_scale,
               "max_faces": args.max_faces, "look_every": args.look_every,
               "machine": machine_info(), **result}
    write_json(RESULTS / f"{args.tag}_summary.json", summary)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
