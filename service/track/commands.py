"""Video commands: ``clips``, ``track``, ``evaluate-track``, ``score-track``, ``plot-track``, ``compare-looks`` and ``select-dynamics``::

    digital-eye clips --out ../cache/clips-train --size 1280x720 --frames 60 --n 6 --seed 11 --split train
    digital-eye select-dynamics --data ../cache/clips-train --detector cnn --model models/scenes-cnn \\
        --json docs/results/track_dynamics_cnn.json
    digital-eye track VIDEO_OR_FOLDER --json out.json --method track --detector cnn \\
        --dynamics docs/results/track_dynamics_cnn.json
    digital-eye evaluate-track --data ../cache/clips-test --detector cnn --model models/scenes-cnn \\
        --dynamics docs/results/track_dynamics_cnn.json --json docs/results/track_cnn.json --plots docs/figures
    digital-eye compare-looks --data ../cache/clips-train --detector cnn --model models/scenes-cnn \\
        --dynamics docs/results/track_dynamics_cnn.json --json docs/results/track_looks_cnn.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ..bench.scenes import SPLITS
from ..bench.scenes_commands import DEFAULT_FACES
from ..commandline import command_line, limit_threads, parse_size, relative_path
from ..engine.backend import Backend
from ..eye.backends import BACKENDS, backend_named
from ..eye.model import default_model_dir
from ..eye.results import FALLBACKS
from ..fit.dataset import load_dataset
from ..plotting import require_pyplot
from .clip_set import generate_clips, load_clips
from .clips import ClipOptions
from .evaluation import LEAKS, SIGMAS, method_set, ratios, run_methods, select_dynamics
from .frames import read_frames
from .looks import VARIANT_SETS, compare_looks
from .methods import COMPARED, METHODS, FrameMethod, answer_json, tracker_options


def _backend(args: argparse.Namespace) -> Backend:
    """The model of ``--model`` or the shipped one of ``--detector``, its backend available."""
    why = backend_named(args.detector).unavailable()
    if why:
        raise ValueError(why)
    backend = Backend.load(args.model or default_model_dir(args.detector))
    if backend.name != args.detector:
        raise ValueError(f"the model at {args.model} is for the {backend.name!r} detector, not {args.detector!r}")
    return backend


def _summary_line(name: str, s: dict) -> str:
    """One method's summary (:func:`~service.track.scoring.summarize`) as a line of output."""
    return (f"{name:6s} hit {s['hit_rate']}  error {s['mean_grid_error']}  mean {s['mean_ms']:.1f} ms  "
            f"median {s['median_ms']:.1f} ms  re-acquired within 3: {s['reacquired_within_3']}")


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")


def cmd_clips(args: argparse.Namespace) -> int:
    width, height = parse_size(args.size)
    options = ClipOptions(width=width, height=height, frames=args.frames, n=args.n, seed=args.seed, split=args.split,
                          cuts=args.cuts, faces_per_scene=args.faces_per_scene, group_faces=args.group_faces,
                          min_face=args.min_face,
                          max_face=args.max_face, quality=args.quality)
    faces = load_dataset(args.faces)
    t0 = time.perf_counter()
    summaries = generate_clips(faces, options, args.out, force=args.force, progress=not args.quiet,
                               command=command_line(), faces_root=relative_path(args.faces), video=args.video)
    print(f"wrote {len(summaries)} clips of {args.frames} frames at {width}x{height} (split {args.split}) to {args.out} "
          f"in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    """Follow the faces of one video (or folder of frames) and write the per-frame JSON."""
    limit_threads(args.threads)
    backend = _backend(args)
    options = tracker_options(args.dynamics, args.max_faces, args.acquire_fallback, args.sweep_fixations, backend.name,
                              args.look_every)
    method = FrameMethod(args.method, backend, options)
    frames, times = [], []
    for i, gray in enumerate(read_frames(args.input)):
        answer = method(gray)
        frames.append(answer_json(i, answer))
        times.append(answer.ms)
    out = {"n_frames": len(frames), "method": args.method, "mean_ms": round(float(np.mean(times)), 3),
           "median_ms": round(float(np.median(times)), 3), "detector": backend.name,
           "command": command_line(), "frames": frames}
    _write_json(args.json, out)
    print(f"{len(frames)} frames, {args.method}: mean {out['mean_ms']:.1f} ms, median {out['median_ms']:.1f} ms -> {args.json}")
    return 0


def cmd_evaluate_track(args: argparse.Namespace) -> int:
    """All methods side by side on a clip set."""
    if args.plots:
        require_pyplot()
    limit_threads(args.threads)
    backend = _backend(args)
    clips = load_clips(args.data)[: args.limit]
    options = tracker_options(args.dynamics, args.max_faces, args.acquire_fallback, args.sweep_fixations, backend.name,
                              args.look_every)
    t0 = time.perf_counter()
    run = run_methods(clips, backend, method_set(backend, options, args.methods), progress=not args.quiet)
    out = {"command": command_line(), "data": relative_path(args.data), "clips": len(clips),
           "detector": backend.name, "model": relative_path(args.model) if args.model else backend.model.name,
           "threads": args.threads, "dynamics": relative_path(args.dynamics) if args.dynamics else None,
           "tracker": {"dynamics": options.dynamics.to_dict(), "cut_threshold": options.cut_threshold,
                       "max_faces": options.max_faces, "acquire_fallback": options.wide.fallback,
                       "look": {k: getattr(options, k) for k in ("window_faces", "min_window", "look_face_px", "finer_looks",
                                                                 "scan_gap", "scan_min_probability", "sweep_every",
                                                                 "sweep_window", "sweep_face_px", "sweep_fixations",
                                                                 "sweep_min_probability", "wide_from_lost",
                                                                 "look_every", "drift")}},
           "methods": run["methods"], "ratios": ratios(run["methods"]), "seconds": round(time.perf_counter() - t0, 1)}
    _write_json(args.json, out)
    if args.frames_json:
        _write_json(args.frames_json, {"command": out["command"], "frames": run["frames"]})
    if args.plots:
        from .plots import plot_per_frame

        name = Path(args.json).stem
        plot_per_frame(run["frames"], Path(args.plots) / f"{name}.png", f"{name}: per-frame cost and error ({backend.name})")
    for name, s in run["methods"].items():
        print(_summary_line(name, s))
    print(json.dumps(out["ratios"]))
    return 0


def cmd_select_dynamics(args: argparse.Namespace) -> int:
    """Choose the tracker's transition model and cut threshold on training clips."""
    limit_threads(args.threads)
    backend = _backend(args)
    clips = [c for root in args.data for c in load_clips(root)][: args.limit]
    t0 = time.perf_counter()
    sel = select_dynamics(clips, backend, tracker_options(None, args.max_faces, detector=backend.name), args.sigmas, args.leaks,
                          progress=not args.quiet)
    out = {"command": command_line(), "data": [relative_path(d) for d in args.data], "clips": len(clips),
           "detector": backend.name,
           "model": relative_path(args.model) if args.model else backend.model.name, **sel,
           "seconds": round(time.perf_counter() - t0, 1)}
    _write_json(args.json, out)
    print(f"chosen {sel['chosen']} -> {args.json}")
    return 0


def cmd_compare_looks(args: argparse.Namespace) -> int:
    """The tracking-look and acquisition settings side by side on training clips."""
    limit_threads(args.threads)
    backend = _backend(args)
    clips = load_clips(args.data)[: args.limit]
    t0 = time.perf_counter()
    base = tracker_options(args.dynamics, args.max_faces, detector=backend.name)
    res = compare_looks(clips, backend, base, VARIANT_SETS[args.variants], progress=not args.quiet)
    out = {"command": command_line(), "data": relative_path(args.data), "clips": len(clips), "detector": backend.name,
           "model": relative_path(args.model) if args.model else backend.model.name, **res,
           "seconds": round(time.perf_counter() - t0, 1)}
    _write_json(args.json, out)
    for name, s in [*res["variants"].items(), *((k, v) for k, v in res.items() if k != "variants")]:
        print(f"{name}: hit {s['hit_rate']}  mean {s['mean_ms']:.1f} ms  re-acquired within 3: {s['reacquired_within_3']}  "
              f"modes {s['modes']} {s['mode_ms']}")
    return 0


def cmd_score_track(args: argparse.Namespace) -> int:
    """Another tracker's per-frame answers, scored like evaluate-track's methods."""
    from .external import made_by, score_answers

    if not args.answers.is_dir():
        raise FileNotFoundError(f"no answers folder {args.answers}")
    clips = load_clips(args.data)[: args.limit]
    summary = score_answers(clips, args.answers)
    out = {"command": command_line(), "data": relative_path(args.data), "clips": len(clips),
           "answers": relative_path(args.answers), "made_by": made_by(clips, args.answers), "methods": {args.name: summary}}
    _write_json(args.json, out)
    print(_summary_line(args.name, summary))
    return 0


def cmd_plot_track(args: argparse.Namespace) -> int:
    """Draw evaluate-track's figure again from its ``--frames-json``."""
    from .plots import plot_per_frame

    require_pyplot("plot-track")
    if not args.frames_json.is_file():
        raise FileNotFoundError(f"no such file: {args.frames_json}")
    frames = json.loads(args.frames_json.read_text()).get("frames")
    if not isinstance(frames, dict) or not frames:
        raise ValueError(f"{args.frames_json} is not an evaluate-track --frames-json file")
    out = plot_per_frame(frames, args.out, f"{args.out.stem}: per-frame cost and error ({args.title})")
    print(f"wrote {out}")
    return 0


def _model_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--detector", choices=sorted(BACKENDS), default="haar", help="detector backend (default %(default)s)")
    p.add_argument("--model", default=None, help="model folder (default: the backend's shipped model)")
    p.add_argument("--max-faces", type=int, default=1, help="faces to follow at most (default %(default)s)")
    p.add_argument("--threads", type=int, default=1, help="threads for OpenCV/BLAS (default %(default)s: per-core speed)")


def _tracker_arguments(p: argparse.ArgumentParser) -> None:
    """The tracker's own settings, for the commands that run one as asked (``track``,
    ``evaluate-track``); ``compare-looks`` and ``select-dynamics`` set them per variant."""
    p.add_argument("--look-every", type=int, default=None,
                   help="track: look at a followed face on every Nth frame only, the frames between answered from the "
                        "prediction (default: the detector's own, 2 for both the CNN and the cascade; docs/tracking.md)")
    p.add_argument("--acquire-fallback", choices=FALLBACKS, default="none",
                   help="track: scan the whole frame when (re-)acquisition's eye finds no face (default %(default)s)")
    p.add_argument("--sweep-fixations", type=int, default=None,
                   help="track: looks per swept frame while no face is followed (default: the detector's own, 1 for both; "
                        "with the finer sweeps 2 found more small faces on the training clips, at about a glimpse "
                        "more per swept frame; docs/tracking.md)")


def register(subparsers) -> None:
    """Add ``clips``, ``track``, ``evaluate-track`` and ``select-dynamics``."""
    d = ClipOptions()
    p = subparsers.add_parser("clips", help="write labelled synthetic video clips (moving camera, moving faces, cuts)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="output folder (must be empty unless --force)")
    p.add_argument("--size", default=f"{d.width}x{d.height}", help="frame WIDTHxHEIGHT (default %(default)s)")
    p.add_argument("--frames", type=int, default=d.frames, help="frames per clip (default %(default)s)")
    p.add_argument("--n", type=int, default=d.n, help="clips (default %(default)s)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--split", choices=SPLITS, default=d.split, help="faces held out of the fold-0 models (test), the others (train), or all")
    p.add_argument("--faces", default=DEFAULT_FACES, help="face dataset folder (default %(default)s)")
    p.add_argument("--cuts", type=int, default=d.cuts, help="hard cuts per clip (default %(default)s)")
    p.add_argument("--faces-per-scene", type=int, default=d.faces_per_scene, help="1..this many faces per scene")
    p.add_argument("--group-faces", action="store_true",
                   help="a scene's faces stay side by side (a meeting) instead of each wandering the scene")
    p.add_argument("--min-face", type=float, default=d.min_face, help="smallest face side in the frame, px")
    p.add_argument("--max-face", type=float, default=d.max_face, help="largest face side in the frame, px")
    p.add_argument("--quality", type=int, default=d.quality, help="JPEG quality (default %(default)s)")
    p.add_argument("--video", action="store_true", help="also write each clip as an MJPG .avi")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_clips)

    p = subparsers.add_parser("track", help="follow faces through a video or a folder of frames")
    p.add_argument("input", type=Path, help="a video file (OpenCV's reader) or a folder of frames in name order")
    p.add_argument("--json", type=Path, required=True, help="where to write the per-frame answers")
    p.add_argument("--method", choices=METHODS, default="track", help="track (belief carried over), eye or full per frame, or "
                   "toolbox (the original toolbox's one fixation per frame, an anchor)")
    p.add_argument("--dynamics", type=Path, default=None, help="a select-dynamics JSON (default: the built-in transition model)")
    _model_arguments(p)
    _tracker_arguments(p)
    p.set_defaults(func=cmd_track)

    p = subparsers.add_parser("evaluate-track", help="score track, eye and full side by side on a clip set")
    p.add_argument("--data", type=Path, required=True, help="a clip set (digital-eye clips)")
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--frames-json", type=Path, default=None, help="also write every frame's record here")
    p.add_argument("--plots", type=Path, default=None, help="folder for the per-frame cost/error figure")
    p.add_argument("--methods", nargs="+", choices=METHODS, default=list(COMPARED),
                   help="default: %(default)s (toolbox: the original toolbox's tracker, an anchor)")
    p.add_argument("--dynamics", type=Path, default=None, help="a select-dynamics JSON chosen on training clips")
    p.add_argument("--limit", type=int, default=None, help="only the first N clips")
    p.add_argument("--quiet", action="store_true")
    _model_arguments(p)
    _tracker_arguments(p)
    p.set_defaults(func=cmd_evaluate_track)

    p = subparsers.add_parser("plot-track", help="draw evaluate-track's per-frame figure from its --frames-json")
    p.add_argument("frames_json", type=Path, help="the --frames-json of an evaluate-track run")
    p.add_argument("--out", type=Path, required=True, help="the PNG to write")
    p.add_argument("--title", default="", help="the detector, for the title")
    p.set_defaults(func=cmd_plot_track)

    p = subparsers.add_parser("score-track", help="score another tracker's per-frame answers (track's JSON, one per clip)")
    p.add_argument("--data", type=Path, required=True, help="a clip set (digital-eye clips)")
    p.add_argument("--answers", type=Path, required=True, help="a folder of CLIP.json files in digital-eye track's schema")
    p.add_argument("--name", default="answers", help="the method's name in the JSON (default %(default)s)")
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--limit", type=int, default=None, help="only the first N clips")
    p.set_defaults(func=cmd_score_track)

    p = subparsers.add_parser("compare-looks", help="the tracking-look and acquisition settings side by side (training clips)")
    p.add_argument("--data", type=Path, required=True,
                   help="a TRAINING clip set (digital-eye clips --split train) to choose on")
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--dynamics", type=Path, default=None, help="a select-dynamics JSON chosen on training clips")
    p.add_argument("--variants", choices=tuple(VARIANT_SETS), default="session2",
                   help="which set of settings (docs/tracking.md; default session2); before-after: the "
                        "fifth session's choices beside the default, for test clips once chosen; new-scene: "
                        "the default with and without the full scan of a new scene")
    p.add_argument("--limit", type=int, default=None, help="only the first N clips")
    p.add_argument("--quiet", action="store_true")
    _model_arguments(p)
    p.set_defaults(func=cmd_compare_looks)

    p = subparsers.add_parser("select-dynamics", help="choose the tracker's transition model and cut threshold on training clips")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="TRAINING clip sets (digital-eye clips --split train), pooled")
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--sigmas", type=float, nargs="+", default=list(SIGMAS), help="diffusion widths tried (default %(default)s)")
    p.add_argument("--leaks", type=float, nargs="+", default=list(LEAKS), help="leaks tried (default %(default)s)")
    p.add_argument("--limit", type=int, default=None, help="only the first N clips")
    p.add_argument("--quiet", action="store_true")
    _model_arguments(p)
    p.set_defaults(func=cmd_select_dynamics)
