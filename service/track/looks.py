"""``compare-looks``: the tracking-look and acquisition settings side by side on training clips.

The settings issue 12's second session chose (docs/tracking.md) against the ones before,
each a :class:`~service.eye.tracking.TrackerOptions` variant of the chosen transition
model, run interleaved frame by frame with the per-frame eye and full scan (as
``evaluate-track`` runs its methods), so their times compare under the same load.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from ..engine.backend import Backend
from ..eye.results import SearchOptions
from ..eye.tracking import TrackerOptions
from .clip_set import Clip
from .evaluation import run_methods
from .methods import FrameMethod

BEFORE = {"window_faces": 3.0, "min_window": 7, "look_face_px": 48.0, "finer_looks": False, "scan_gap": 0,
          "scan_min_probability": 0.0, "sweep_every": 1}
"""The tracking look and acquisition of the first session."""
FULL_FALLBACK = {"wide": SearchOptions(trace=False, fallback="full")}
"""Acquisition backed by the full scan (``evaluate-track --acquire-fallback full``)."""
VARIANTS: dict[str, dict] = {
    "before: window 3 faces / 7 cells, 48 px, model's resolution": BEFORE,
    "window 2 faces / 5 cells, 32 px": {**BEFORE, "window_faces": 2.0, "min_window": 5, "look_face_px": 32.0},
    "window 2 / 5, finer looks at 40 px": {"sweep_every": 1},
    "window 2 / 5, finer looks at 32 px": {"sweep_every": 1, "look_face_px": 32.0},
    "chosen: finer looks at 40 px, sweep every 5 (9 cells)": {},
    "chosen but sweep every 3": {"sweep_every": 3},
    "chosen but sweep every 8": {"sweep_every": 8},
    "chosen but sweep window 7": {"sweep_window": 7},
    "fallback, before": {**BEFORE, **FULL_FALLBACK},
    "fallback, scan faces p >= 0.5, gap 5, no sweep": {**FULL_FALLBACK, "sweep_every": 1},
    "fallback, same at 32 px": {**FULL_FALLBACK, "sweep_every": 1, "look_face_px": 32.0},
    "fallback, same without the gap": {**FULL_FALLBACK, "sweep_every": 1, "scan_gap": 0},
    "fallback, chosen (sweep every 5)": FULL_FALLBACK,
    "fallback, chosen but sweep every 8": {**FULL_FALLBACK, "sweep_every": 8},
    "fallback, chosen but sweep window 7": {**FULL_FALLBACK, "sweep_window": 7},
}
"""Name -> the fields replaced in the base options (empty: the built-in defaults)."""


def compare_looks(clips: Sequence[Clip], backend: Backend, base: TrackerOptions,
                  variants: dict[str, dict] = VARIANTS, progress: bool = False) -> dict:
    """Every variant, the per-frame eye and the full scan on the same frames.

    Returns
    -------
    dict
        ``{"variants": {name: {"options": ..., **summary, "mode_ms": {mode: mean ms}}}, "eye": ..., "full": ...}``.
    """
    methods = {name: FrameMethod("track", backend, dataclasses.replace(base, **kw)) for name, kw in variants.items()}
    methods["eye"] = FrameMethod("eye", backend, base)
    methods["full"] = FrameMethod("full", backend, base)
    run = run_methods(clips, backend, methods, progress=progress)
    out: dict = {"variants": {}}
    for name, summary in run["methods"].items():
        recs = run["frames"][name]
        modes = sorted({r["mode"] for r in recs})
        mode_ms = {m: round(float(np.mean([r["ms"] for r in recs if r["mode"] == m])), 2) for m in modes}
        entry = {**summary, "mode_ms": mode_ms}
        if name in variants:
            entry["options"] = {k: (v.fallback if isinstance(v, SearchOptions) else v) for k, v in variants[name].items()}
            out["variants"][name] = entry
        else:
            out[name] = entry
    return out
