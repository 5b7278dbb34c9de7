"""``compare-looks``: tracking-look and acquisition settings side by side on training clips.

Named sets of :class:`~service.eye.tracking.TrackerOptions` variants of the chosen
transition model, each run interleaved frame by frame with the per-frame eye and full scan
(as ``evaluate-track`` runs its methods), so their times compare under the same load:
``session2``, the settings issue 12's second session chose against the ones before;
``sweeps``, the fifth session's candidates for finer sweeps; ``before-after``, its rounds'
choices beside the default, run on the test clips once chosen; ``new-scene``, the sixth
session's full scan of a new scene; ``window``, its smaller tracking looks; ``cascade-sweeps``,
the cascade's sweeps; and the later sessions' sets below (docs/tracking.md).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from ..engine.backend import Backend
from ..eye.results import SearchOptions
from ..eye.tracker_options import FINER_SWEEPS, LIGHT_SWEEPS
from ..eye.tracking import MODEL_SWEEPS, STREAM_OPTIONS, TrackerOptions
from .clip_set import Clip
from .evaluation import run_methods
from .methods import FrameMethod

BEFORE = {"window_faces": 3.0, "min_window": 7, "look_face_px": 48.0, "finer_looks": False, "scan_gap": 0,
          "scan_min_probability": 0.0, "sweep_every": 1}
"""The tracking look and acquisition of the first session."""
FULL_FALLBACK = {"wide": SearchOptions(trace=False, fallback="full")}
"""Acquisition backed by the full scan (``evaluate-track --acquire-fallback full``)."""
TWO = {"sweep_window": 9, "sweep_fixations": 2, "wide_from_lost": False}
"""The sweeps' window and fixations, and the whole-frame search from the prior, before the
fifth session's third and fourth rounds."""
MODEL_SWEEP = {**MODEL_SWEEPS, **TWO}
"""Sweeps at the model's resolution, the built-in default before the fifth session (spelled
out, as every variant here, so that it keeps its meaning when the defaults change)."""
FIRST_ROUND = {"sweep_min_probability": 0.5, **TWO}
"""The fifth session's first round of candidates kept a sweep's face as any other."""
ROUND2 = {"sweep_face_px": 60.0, "sweep_min_probability": 0.98, **TWO}
"""The second round's choice: finer sweeps, their faces kept at 0.98."""
CARRY = {"wide_from_lost": True}
"""The fourth round's change: the whole-frame searches between sweeps start from the carried belief."""
SESSION2: dict[str, dict] = {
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
"""Name -> the fields replaced in the base options, as they were run in the second session
(each of them with :data:`MODEL_SWEEP` added, see :data:`VARIANT_SETS`)."""
SWEEPS: dict[str, dict] = {
    "sweeps at the model's resolution (before)": MODEL_SWEEP,
    "before, with the full-scan fallback": {**MODEL_SWEEP, **FULL_FALLBACK},
    "finer sweeps, 40 px faces, 9 cells": {**FIRST_ROUND, "sweep_face_px": 40.0},
    "finer sweeps, 50 px faces, 9 cells": {**FIRST_ROUND, "sweep_face_px": 50.0},
    "finer sweeps, 60 px faces, 9 cells": {**FIRST_ROUND, "sweep_face_px": 60.0},
    "finer sweeps, 50 px faces, 7 cells": {**FIRST_ROUND, "sweep_face_px": 50.0, "sweep_window": 7},
    "finer sweeps, 50 px faces, 11 cells": {**FIRST_ROUND, "sweep_face_px": 50.0, "sweep_window": 11},
    **{f"finer sweeps, 60 px, their faces kept at p >= {p}": {"sweep_face_px": 60.0, "sweep_min_probability": p, **TWO}
       for p in (0.8, 0.9, 0.95, 0.98)},
    **{f"round 3: {px:.0f} px, {w} cells, {f} fixation{'s' * (f > 1)}": {**ROUND2, "sweep_face_px": px, "sweep_window": w,
                                                                         "sweep_fixations": f}
       for px, w, f in ((60.0, 9, 1), (60.0, 5, 2), (80.0, 9, 2), (80.0, 9, 1), (60.0, 7, 1))},
    "round 4: sweeps at the model's resolution, carried": {**MODEL_SWEEP, **CARRY},
    "round 4: 60 px, 9 cells, 2 fixations, carried": {**ROUND2, **CARRY},
    "round 4: 60 px, 9 cells, 1 fixation, carried": {**ROUND2, **CARRY, "sweep_fixations": 1},
    "round 4: 80 px, 9 cells, 2 fixations, carried": {**ROUND2, **CARRY, "sweep_face_px": 80.0},
}
"""The fifth session's candidates (docs/tracking.md, "Finer sweeps")."""
BEFORE_AFTER: dict[str, dict] = {
    "before: sweeps at the model's resolution": MODEL_SWEEP,
    "round 1: 60 px, 9 cells, faces kept at p >= 0.5": {"sweep_face_px": 60.0, **FIRST_ROUND},
    "round 2: 60 px, 9 cells, 2 fixations, p >= 0.98": ROUND2,
    "round 3: 60 px, 5 cells, 2 fixations, p >= 0.98": {**ROUND2, "sweep_window": 5},
    "the default (round 4: 60 px, 9 cells, 1 fixation, p >= 0.98, carried)": {},
    "the default with --sweep-fixations 2": {"sweep_fixations": 2},
    "before, with the full-scan fallback": {**MODEL_SWEEP, **FULL_FALLBACK},
    "the default, with the full-scan fallback": FULL_FALLBACK,
}
"""The fifth session's rounds beside the sweeps before them, for the test clips once chosen."""
NO_SCAN = {"scan_new_scene": False}
"""The sixth session's full scan of a new scene, off: every set before it ran without."""
NEW_SCENE: dict[str, dict] = {
    "the default before (no scan of a new scene)": NO_SCAN,
    "the default, scanning new scenes": {"scan_new_scene": True},
}
"""The sixth session's candidate: the full scan on a new scene the whole-frame search found no face in."""
WINDOW: dict[str, dict] = {
    "5-cell tracking looks (the sixth session's default)": {"scan_new_scene": True, "min_window": 5},
    "3-cell tracking looks": {"scan_new_scene": True, "min_window": 3},
}
"""The sixth session's second candidate: a smaller window for the tracking looks."""
CASCADE_SWEEPS: dict[str, dict] = {
    "finer sweeps, scanning new scenes (the sixth session's default)": {"scan_new_scene": True},
    "sweeps at the model's resolution, scanning new scenes": {**MODEL_SWEEPS, "scan_new_scene": True},
}
"""The sixth session's question for the cascade: the finer sweeps, or the ones before them."""
FOVEA = "fovea"
"""The key of a variant's :class:`~service.eye.fovea.FoveaOptions` fields."""
PADDED_INPUT: dict[str, dict] = {
    "patches rendered as planned (the sixth session's default)": {FOVEA: {"input_multiple": 1, "align_tolerance": 0.0}},
    "the padding spent on resolution": {FOVEA: {"input_multiple": 32, "align_tolerance": 0.0}},
    "the padding spent on resolution, or up to 7 % coarser for a smaller padded size":
        {FOVEA: {"input_multiple": 32, "align_tolerance": 0.07}},
}
"""The seventh session's question for the CNN: its input is padded to multiples of 32 pixels."""
LOOK_PX: dict[str, dict] = {
    f"tracking looks rendering the face at {px:.0f} px{' (the default)' * (px == 40.0)}": {"look_face_px": px}
    for px in (40.0, 32.0, 28.0)
}
"""The seventh session's second question, with the padding spent on resolution: coarser tracking looks."""
SCAN_SCORE: dict[str, dict] = {
    "a scan's face kept by its share of the scan's box scores (the default)": {"scan_min_score": 0.0},
    "a scan's face also kept when its best box scores >= 0.5": {"scan_min_score": 0.5},
}
"""The seventh session's third question: a real face among weak strays, dropped by its share."""
VERIFY_SCORE: dict[str, dict] = {
    f"a new scene's face checked by the scan below a box score of {v}" if v else
    "a new scene's face taken as found (the seventh session's default)": {"verify_score": v}
    for v in (0.0, 0.5, 0.6, 0.7, 0.8)
}
"""The eighth session's question for the CNN: after a cut, the glimpse's face on weak boxes only
(often a stray while the real face is too small for the glimpse), checked by the new-scene scan."""
FACE_SIDE: dict[str, dict] = {
    "the followed face's size by its box's longer side (the default)": {"face_side": "longer"},
    "the followed face's size by its box's width": {"face_side": "width"},
}
"""The eighth session's second question: the CNN's boxes are taller than the face, so a look
sized by the longer side renders the face smaller than planned, and loses it. (The names are
those of the runs that chose "width", docs/results/track_face_side_cnn_train*.json, when
"longer" was the default.)"""
SCAN_SCALE: dict[str, dict] = {
    f"the whole-frame scans on the frame resized by {v}{' (the default)' * (v == 1.0)}": {"scan_scale": v}
    for v in (1.0, 0.75, 0.6, 0.5)
}
"""The ninth session's question for the CNN: a scan of the whole 720p frame costs 181 ms, at
0.75 of its side 79 ms and at half 44 ms, while the clips' faces are at least 40 px."""
VERIFY_PROBABILITY: dict[str, dict] = {
    f"a new scene's face checked by the scan below a probability of {v}" if v else
    "a new scene's face taken as found (the default)": {"verify_probability": v}
    for v in (0.0, 0.6, 0.7, 0.8)
}
"""The ninth session's question for the cascade: after a cut, a face the eye believes in weakly
(on training clips the misses were large strays at 0.41-0.78), checked by the new-scene scan."""
VERIFY_KEEPS_EYE: dict[str, dict] = {
    "a new scene's face taken as found (the default)": {"verify_probability": 0.0},
    **{f"checked by the scan below a probability of {v}, the eye's face kept if the scan keeps none":
       {"verify_probability": v, "verify_keeps_eye": True} for v in (0.6, 0.7)},
}
"""The ninth session's second question for the cascade: the check of ``verify-probability``
dropped right faces whose share of the scan's boxes was diluted by strays; the eye's face
stands when the scan keeps none."""
ORDINALS = {1: "single", 2: "second", 3: "third", 4: "fourth"}
"""How the look-every variants' names (the keys of their JSONs) say every n-th frame."""


def _drifted(*every: int) -> dict[str, dict]:
    """Variants with a look on every n-th frame and the belief drifted, named as they ran."""
    return {f"a look on every {ORDINALS[v]} frame, the belief moved on at the face's velocity":
            {"look_every": v, "drift": True} for v in every}


LOOK_EVERY: dict[str, dict] = {
    f"a look on every {ORDINALS[v]} frame, the frames between predicted" if v > 1 else
    "a look on every frame (the default)": {"look_every": v, "predict_confirmed": False}
    for v in (1, 2, 3)
}
"""The tenth session's question: on the training clips' labels a face moves 0.6-0.7 cells per
frame at the 95th percentile, and its step from the last two frames predicts the next one
within 0.11-0.15 cells; so a followed face need not be looked at on every frame."""
LOOK_EVERY_DRIFT: dict[str, dict] = {
    "a look on every frame (the default)": {"look_every": 1},
    **_drifted(1, 2, 3, 4),
}
"""The tenth session's second question: the look after predicted frames starts from a belief
only diffused around the last place, while the face went on moving (and a face just acquired
is not predicted, ``predict_confirmed``)."""
CASCADE_LOOK_EVERY: dict[str, dict] = {
    "a look on every frame (the default)": {"look_every": 1, "drift": False},
    **_drifted(2, 3),
}
"""The tenth session's third question, for the cascade: its tracked frames cost more than the
CNN's (a cascade look), so frames answered from the prediction save more."""
STREAM_NOW = {**STREAM_OPTIONS, "look_every": 1, "drift": False}
"""``/v1/track``'s CNN tracker (:data:`~service.eye.tracking.STREAM_OPTIONS`, a look on every frame)."""
STREAM_LOOK_EVERY: dict[str, dict] = {
    "the stream's settings, a look on every frame (/v1/track's default)": STREAM_NOW,
    "the stream's settings, a look on every second frame (look_every=2)": {**STREAM_NOW, "look_every": 2, "drift": True},
}
"""The tenth session's report for ``/v1/track?look_every=2``: the stream's own settings
(:data:`~service.eye.tracking.STREAM_OPTIONS`), with and without frames answered from the
prediction."""
STREAM_REACQUIRE: dict[str, dict] = {
    "the stream's settings, a lost face searched for on the same frame (/v1/track's default)":
        {**STREAM_OPTIONS, "reacquire_at_once": True},
    "the stream's settings, a lost face searched for on the next frame": {**STREAM_OPTIONS, "reacquire_at_once": False},
}
"""The eleventh session's question for ``/v1/track``: a frame whose look lost the face and then
searched the whole frame took 70-80 ms on the server, over two frame intervals at 30 frames/s."""
STREAM_SCAN: dict[str, dict] = {
    "the stream's settings, a new scene not scanned (/v1/track's default)": dict(STREAM_OPTIONS),
    **{f"the stream's settings, a new scene scanned whole at {v} of its side":
       {**STREAM_OPTIONS, "scan_new_scene": True, "scan_scale": v} for v in (1.0, 0.75, 0.5)},
}
"""The eleventh session's second question for ``/v1/track``: its settings find 0.890 of the
training clips' faces against the tracker's own 0.9905, which scans a new scene whole when the
glimpse finds no face (181 ms at 720p, 44 ms at half its side)."""
TRACKER_SWEEPS: dict[str, dict] = {
    "the finer sweeps (the default)": dict(FINER_SWEEPS),
    "the model's sweeps (the stream's)": dict(MODEL_SWEEPS),
    "the model's sweeps, a look on every second frame, the belief moved on at the face's velocity":
        {**MODEL_SWEEPS, "look_every": 2, "drift": True},
}
"""The eleventh session's third question, for the tracker's own settings: the finer sweeps
(fifth session) came before a new scene was scanned whole (sixth); with that scan the
stream's cheaper sweeps found 0.988 of the training clips' faces (``stream-scan``)."""
CNN_LOOK_EVERY: dict[str, dict] = {
    "a look on every frame (the default)": {"look_every": 1, "drift": False},
    **_drifted(2),
}
"""The eleventh session's fourth question, for the CNN with the model's sweeps: frames
answered from the prediction between looks (the tenth session asked it with the finer sweeps)."""
EVERY_PIXEL = {"scan_scale": 1.0, "rescan_full": False, "rescan_min_score": 0.0}
"""The :class:`TrackerOptions` fields of a new scene's scan of every pixel, the CNN tracker's
before the twelfth session chose a reduced scan first (``scan-coarse-checked``)."""
SCAN_COARSE_FIRST: dict[str, dict] = {
    "a new scene scanned at every pixel (the default)": dict(EVERY_PIXEL),
    **{f"a new scene scanned at {v} of its side first, at every pixel if that keeps no face":
       {"scan_scale": v, "rescan_full": True} for v in (0.75, 0.5)},
}
"""The twelfth session's question for the CNN: a new scene's scans of every pixel were a third
of the CNN tracker's time on two training sets (17 scans of 140-206 ms, 32 % of the time of
1,200 frames), and the ninth session's reduced scans lost small faces only every pixel shows."""
SCAN_COARSE_CHECKED: dict[str, dict] = {
    "a new scene scanned at every pixel (the default)": dict(EVERY_PIXEL),
    **{f"a new scene scanned at 0.75 of its side first, its face standing if its best box scores >= {v}"
       if v else "a new scene scanned at 0.75 of its side first, at every pixel if that keeps no face":
       {"scan_scale": 0.75, "rescan_full": True, "rescan_min_score": v} for v in (0.0, 0.7, 0.8)},
}
"""The twelfth session's second question: in ``scan-coarse-first`` the reduced scan lost 0.0034
of the training clips' faces (the bar was 0.003), where it kept a stray whose boxes scored
0.52-0.69 and the scan of every pixel found the face at 0.86."""
CNN_LOOK_EVERY_THIRD: dict[str, dict] = {
    "a new scene scanned at every pixel, a look on every second frame (the eleventh session's)": dict(EVERY_PIXEL),
    "a new scene scanned coarse first, a look on every second frame (the default)": {"look_every": 2, "drift": True},
    **_drifted(3),
}
"""The twelfth session's third question, for the CNN once a new scene is scanned coarse first:
a look on every third frame (in the tenth session, on the finer sweeps, 0.9825 of the training
clips' faces against every second frame's 0.9854, at 0.91x the time). The first variant is the
CNN tracker before the twelfth session, for the paired report."""
VERIFY_REACQUIRE: dict[str, dict] = {
    "a lost face searched for by the whole-frame eye (the default)": {"verify_reacquire": False},
    "a lost face's whole-frame search checked by the scan": {"verify_reacquire": True},
}
"""The twelfth session's fourth question, for the CNN: on a training clip the re-acquisitions
after a lost face took strays on weak boxes for 28 frames, where the scan of the frame found the face."""
CNN_SWEEPS_LIGHTER: dict[str, dict] = {
    "two-fixation sweeps, a whole-frame search every 5th frame (the default)": dict(MODEL_SWEEPS),
    "one-fixation sweeps": {**MODEL_SWEEPS, "sweep_fixations": 1},
    "a whole-frame search every 8th frame": {**MODEL_SWEEPS, "sweep_every": 8},
    "one-fixation sweeps, a whole-frame search every 8th frame": dict(LIGHT_SWEEPS),
}
"""The thirteenth session's question for the CNN, whose new scenes are scanned: while no face is
followed, its sweeps at the model's resolution took 12.3 ms per frame (two fixations, and the
whole-frame search every 5th frame), 12 % of the tracker's time on two training sets. The last
variant was chosen (it is the CNN's default now); the names are those of the runs."""
STREAM_SWEEPS_LIGHTER: dict[str, dict] = {
    "the stream's settings (/v1/track's default)": STREAM_NOW,
    "the stream's settings, a whole-frame search every 8th frame": {**STREAM_NOW, "sweep_every": 8},
    "the stream's settings, one-fixation sweeps, a whole-frame search every 8th frame":
        {**STREAM_NOW, "sweep_fixations": 1, "sweep_every": 8},
}
"""The thirteenth session's question for ``/v1/track``: the CNN tracker's lighter sweeps
(``cnn-sweeps-lighter``) with the stream's settings, which scan no new scene, so that the
sweeps find more of its faces."""
CASCADE_SWEEPS_LIGHTER: dict[str, dict] = {
    "the finer sweeps, a whole-frame search every 5th frame (the default)": dict(FINER_SWEEPS),
    "the finer sweeps, a whole-frame search every 8th frame": {**FINER_SWEEPS, "sweep_every": 8},
    "the model's sweeps, one fixation, a whole-frame search every 8th frame (the CNN's)": dict(LIGHT_SWEEPS),
}
"""The thirteenth session's question for the cascade (``--detector haar``): the CNN's lighter
sweeps (``cnn-sweeps-lighter``) and the cascade's own finer sweeps searching the whole frame
less often; on two training sets its acquisitions and re-acquisitions were 67 % and 81 % of its time.
The last variant was chosen (the cascade's own now); the names are those of the runs."""
_ASKED: tuple[tuple[str, dict[str, dict], dict], ...] = (
    ("session2", {name: {**NO_SCAN, **MODEL_SWEEP, **kw} for name, kw in SESSION2.items()}, {}),
    ("sweeps", {name: {**NO_SCAN, **kw} for name, kw in SWEEPS.items()}, {}),
    ("before-after", {name: {**NO_SCAN, **kw} for name, kw in BEFORE_AFTER.items()}, {}),
    ("new-scene", NEW_SCENE, {}),
    ("window", WINDOW, {}),
    ("cascade-sweeps", CASCADE_SWEEPS, {}),
    ("padded-input", PADDED_INPUT, {}),
    ("look-px", LOOK_PX, {}),
    ("scan-score", SCAN_SCORE, {"scan_min_score": 0.0}),
    ("verify-score", VERIFY_SCORE, {"verify_score": 0.0}),
    ("face-side", FACE_SIDE, {"face_side": "longer"}),
    ("scan-scale", SCAN_SCALE, {}),
    ("verify-probability", VERIFY_PROBABILITY, {}),
    ("verify-keeps-eye", VERIFY_KEEPS_EYE, {}),
    ("look-every", LOOK_EVERY, {}),
    ("look-every-drift", LOOK_EVERY_DRIFT, {}),
    ("cascade-look-every", CASCADE_LOOK_EVERY, {"look_every": 1, "drift": False}),
    ("stream-look-every", STREAM_LOOK_EVERY, {}),
    ("stream-reacquire", STREAM_REACQUIRE, {}),
    ("stream-scan", STREAM_SCAN, {}),
    ("tracker-sweeps", TRACKER_SWEEPS, FINER_SWEEPS),
    ("cnn-look-every", CNN_LOOK_EVERY, {"look_every": 1, "drift": False}),
    ("scan-coarse-first", SCAN_COARSE_FIRST, {}),
    ("scan-coarse-checked", SCAN_COARSE_CHECKED, EVERY_PIXEL),
    ("cnn-look-every-third", CNN_LOOK_EVERY_THIRD, {}),
    ("verify-reacquire", VERIFY_REACQUIRE, {}),
    ("cnn-sweeps-lighter", CNN_SWEEPS_LIGHTER, MODEL_SWEEPS),
    ("stream-sweeps-lighter", STREAM_SWEEPS_LIGHTER, {}),
    ("cascade-sweeps-lighter", CASCADE_SWEEPS_LIGHTER, FINER_SWEEPS),
)
"""Every set in the order it was asked, with the defaults its choice changed as they were
before it: each set runs with the defaults of its own day, so it keeps its meaning. A field
changed by several later choices takes its value from before the first of them (the CNN's
sweeps: the finer ones until ``tracker-sweeps``, the model's with two fixations until
``cnn-sweeps-lighter``; the sets between those two were asked for the CNN only, and run the
cascade with the CNN's sweeps of their day too). The cascade's sweeps: the finer ones until
``cascade-sweeps-lighter``."""


def _as_asked(i: int) -> dict:
    """The fields today's defaults changed since set ``i`` of :data:`_ASKED` was asked, as they were then."""
    fields: dict = {}
    for _, _, before in _ASKED[i + 1:]:
        fields.update({k: x for k, x in before.items() if k not in fields})
    return fields


VARIANT_SETS: dict[str, dict[str, dict]] = {
    name: {v: {**_as_asked(i), **kw} for v, kw in variants.items()} for i, (name, variants, _) in enumerate(_ASKED)
}
"""``compare-looks --variants NAME``: a set of named variants."""
VARIANTS = VARIANT_SETS["session2"]
"""The default set."""


def compare_looks(clips: Sequence[Clip], backend: Backend, base: TrackerOptions,
                  variants: dict[str, dict] = VARIANTS, progress: bool = False) -> dict:
    """Every variant, the per-frame eye and the full scan on the same frames.

    Returns
    -------
    dict
        ``{"variants": {name: {"options": ..., **summary, "mode_ms": {mode: mean ms}}}, "eye": ..., "full": ...}``,
        and ``"eye, <name>"`` for each variant with a fovea of its own.
    """
    methods: dict[str, FrameMethod] = {}
    eyes: dict[str, FrameMethod] = {}
    for name, kw in variants.items():
        fields = {k: v for k, v in kw.items() if k != FOVEA}
        own = with_fovea(backend, kw.get(FOVEA))
        methods[name] = FrameMethod("track", own, dataclasses.replace(base, **fields))
        if own is not backend:
            eyes[f"eye, {name}"] = FrameMethod("eye", own, base)
    methods["eye"] = FrameMethod("eye", backend, base)
    methods.update(eyes)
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


def with_fovea(backend: Backend, fields: dict | None) -> Backend:
    """``backend``, or a backend of a copy of its model whose fovea has ``fields`` replaced."""
    if not fields:
        return backend
    model = backend.model
    return Backend(dataclasses.replace(model, fovea=dataclasses.replace(model.fovea, **fields)))
