"""``evaluate-track`` and ``select-dynamics``: every method on the same frames of a clip set.

All methods answer the same frames in one process, interleaved frame by frame (frames
decoded once per clip, each method warmed up once before timing), so their times compare
like for like even when the machine's load changes.
The transition model is chosen on *training* clips only (:func:`select_dynamics`): a grid
over the diffusion width and the leak, scored by the tracker's hit rate, the fastest
setting within :data:`HIT_TOLERANCE` of the best winning; the cut threshold is fitted to
the training clips' labelled cuts (:func:`fit_cut_threshold`).
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Sequence

import cv2
import numpy as np
from tqdm import tqdm

from ..engine.backend import Backend
from ..eye.grid import Grid
from ..eye.cut_test import CUT_SCORE, cut_score, cut_signature
from ..eye.tracking import TrackerOptions
from .clip_set import Clip
from .methods import COMPARED, FrameMethod
from .scoring import reacquisition, score_frame, summarize

HIT_TOLERANCE = 0.01
"""select-dynamics: the fastest setting whose hit rate is within this of the best wins."""
SIGMAS = (0.5, 1.0, 2.0)
"""Diffusion widths (cells per frame) tried by select-dynamics."""
LEAKS = (0.01, 0.05, 0.2)
"""Leaks (chance of a jump anywhere) tried by select-dynamics."""


def clip_frames(clip: Clip) -> list[np.ndarray]:
    """The clip's frames as grey pixels (decoded once, shared by every method)."""
    return [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in clip.frames]


def run_methods(clips: Sequence[Clip], backend: Backend, methods: dict[str, FrameMethod],
                progress: bool = False) -> dict:
    """Run every method over every clip; their summaries and per-frame records.

    Returns
    -------
    dict
        ``{"methods": {name: summary}, "frames": {name: [{clip, index, ms, error, mode}]}}``.
    """
    first = clip_frames(clips[0])[0]
    for m in methods.values():  # warm: detectors built, plans computed, caches filled
        m(first)
        m.reset()
    scores = {k: [] for k in methods}
    cuts = {k: [] for k in methods}
    records = {k: [] for k in methods}
    bar = tqdm(total=sum(len(c.frames) for c in clips) * len(methods), desc="frames", unit="frame", disable=not progress)
    for clip in clips:
        frames = clip_frames(clip)
        grid = Grid(frames[0].shape[1], frames[0].shape[0], backend.model.grid_size)
        clip_scores = {k: [] for k in methods}
        for m in methods.values():
            m.reset()
        for labels, gray in zip(clip.labels, frames):
            for name, m in methods.items():  # interleaved: a change in the machine's load hits every method alike
                answer = m(gray)
                s = score_frame(grid, labels, answer)
                clip_scores[name].append(s)
                records[name].append({"clip": clip.name, "index": labels["index"], "ms": round(answer.ms, 3),
                                      "error": round(min(s.errors), 3) if s.errors else None, "mode": answer.mode,
                                      "cut": labels["cut"]})
                bar.update()
        for name in methods:
            scores[name] += clip_scores[name]
            cuts[name] += reacquisition(clip, clip_scores[name])
    bar.close()
    summaries = {k: summarize(scores[k], cuts[k]) for k in methods}
    for name, recs in records.items():
        modes = [r["mode"] for r in recs]
        summaries[name]["modes"] = {m: modes.count(m) for m in sorted(set(modes))}
    return {"methods": summaries, "frames": records}


def ratios(summaries: dict) -> dict:
    """Tracking's time against the per-frame eye's and the full scan's, and the hit-rate gap."""
    out = {}
    t = summaries.get("track")
    for other in ("eye", "full", "toolbox"):
        o = summaries.get(other)
        if t and o:
            out[f"track_over_{other}_mean_ms"] = round(t["mean_ms"] / o["mean_ms"], 4)
            out[f"track_over_{other}_median_ms"] = round(t["median_ms"] / o["median_ms"], 4)
            if t["hit_rate"] is not None and o["hit_rate"] is not None:
                out[f"track_minus_{other}_hit_rate"] = round(t["hit_rate"] - o["hit_rate"], 4)
    return out


def cut_scores(clips: Sequence[Clip]) -> tuple[np.ndarray, np.ndarray]:
    """The cut test's score between consecutive frames, and whether the label says cut."""
    score, cut = [], []
    for clip in clips:
        prev = None
        for labels, gray in zip(clip.labels, clip_frames(clip)):
            signature = cut_signature(gray)
            if prev is not None:
                score.append(cut_score(signature, prev))
                cut.append(bool(labels["cut"]))
            prev = signature
    return np.array(score), np.array(cut, bool)


def fit_cut_threshold(score: np.ndarray, cut: np.ndarray) -> tuple[float, int]:
    """The threshold with the fewest errors on labelled cuts (midway between neighbouring
    scores); returns it and its number of errors."""
    values = np.unique(score)
    candidates = (values[:-1] + values[1:]) / 2 if len(values) > 1 else values
    errors = [int(np.sum((score > t) != cut)) for t in candidates]
    best = int(np.argmin(errors))
    return float(candidates[best]), errors[best]


def select_dynamics(clips: Sequence[Clip], backend: Backend, base: TrackerOptions = TrackerOptions(),
                    sigmas: Sequence[float] = SIGMAS, leaks: Sequence[float] = LEAKS, progress: bool = False) -> dict:
    """Choose the transition model and cut threshold on training clips (see the module docstring)."""
    score, cut = cut_scores(clips)
    threshold, threshold_errors = fit_cut_threshold(score, cut)
    base = dataclasses.replace(base, cut_threshold=threshold)
    grid = []
    for sigma, leak in tqdm(list(itertools.product(sigmas, leaks)), desc="settings", disable=not progress):
        opts = dataclasses.replace(base, dynamics=dataclasses.replace(base.dynamics, sigma=sigma, leak=leak))
        summary = run_methods(clips, backend, {"track": FrameMethod("track", backend, opts)})["methods"]["track"]
        grid.append({"dynamics": opts.dynamics.to_dict(), **summary})
    best = max(g["hit_rate"] or 0.0 for g in grid)
    winner = min((g for g in grid if (g["hit_rate"] or 0.0) >= best - HIT_TOLERANCE), key=lambda g: g["mean_ms"])
    return {
        "rule": f"the fastest setting (mean ms) whose tracking hit rate is within {HIT_TOLERANCE} of the best",
        "cut_test": {"score": CUT_SCORE, "threshold": threshold, "errors": threshold_errors, "transitions": int(len(cut)),
                     "labelled_cuts": int(cut.sum()),
                     "max_score_without_cut": float(score[~cut].max()) if (~cut).any() else None,
                     "min_score_at_cut": float(score[cut].min()) if cut.any() else None},
        "grid": grid,
        "chosen": {"dynamics": winner["dynamics"], "cut_threshold": threshold, "cut_score": CUT_SCORE},
    }


def method_set(backend: Backend, options: TrackerOptions, names: Sequence[str] = COMPARED) -> dict[str, FrameMethod]:
    """``{name: FrameMethod}`` for the methods to compare."""
    return {n: FrameMethod(n, backend, options) for n in names}
