"""The three ways to answer a video frame by frame, behind one interface.

- ``track``: :class:`~service.eye.tracking.FaceTracker` (the belief carried over, eq. 20);
- ``eye``: the digital eye on every frame from the model's prior (no memory; the model's
  own search, without any fallback);
- ``full``: the full-image scan on every frame;
- ``toolbox``: the original toolbox's tracker, one fixation per frame on the carried
  belief (:class:`~service.eye.toolbox_tracking.ToolboxTracker`), an anchor run only when
  asked for.

Every method gives its faces identities the same way (:class:`~service.eye.tracks.TrackBook`,
by box overlap), so the outputs have one schema; each call is timed from the grey pixels
(reading the frame is the same work for all three and is not timed).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..engine.backend import Backend, SearchRequest
from ..engine.decode import DecodedImage
from ..eye.cut_test import CUT_SCORE
from ..eye.dynamics import Dynamics
from ..eye.results import FULL, MIPOMDP, SearchOptions
from ..eye.toolbox_tracking import ToolboxTracker
from ..eye.tracker_options import detector_options
from ..eye.tracking import FaceTracker, TrackerOptions
from ..eye.tracks import TrackBook, TrackedFace

METHODS = ("track", "eye", "full", "toolbox")
"""The per-frame methods, tracking first."""
COMPARED = METHODS[:3]
"""The methods ``evaluate-track`` compares unless told otherwise (the toolbox's is an anchor)."""


@dataclass(frozen=True)
class FrameAnswer:
    """One frame answered by one method."""

    faces: tuple[TrackedFace, ...]
    map_cell: tuple[int, int]
    ms: float
    n_fixations: int
    mode: str


class FrameMethod:
    """One method over the frames of one video at a time (:meth:`reset` between videos).

    Parameters
    ----------
    method : {"track", "eye", "full", "toolbox"}
    backend : Backend
    options : TrackerOptions
        The tracker's options; ``eye`` runs its ``wide`` search, ``full`` reads ``max_faces``.
    """

    def __init__(self, method: str, backend: Backend, options: TrackerOptions = TrackerOptions()) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.method, self.backend, self.options = method, backend, options
        self.tracker = FaceTracker(backend.model, backend.detectors.get(), options) if method == "track" else None
        self.toolbox = ToolboxTracker(backend.model, backend.detectors.get()) if method == "toolbox" else None
        plain = SearchOptions(trace=False, max_faces=options.max_faces)  # the per-frame eye: the model's own search
        self.request = SearchRequest(FULL if method == "full" else MIPOMDP, plain)
        self.book = TrackBook(options.max_missed)

    def reset(self) -> None:
        """A new video."""
        if self.tracker is not None:
            self.tracker.reset()
        if self.toolbox is not None:
            self.toolbox.reset()
        self.book = TrackBook(self.options.max_missed)

    def __call__(self, gray: np.ndarray) -> FrameAnswer:
        t0 = time.perf_counter()
        if self.tracker is not None:
            step = self.tracker.step(gray)
            return FrameAnswer(step.faces, step.result.map_cell, (time.perf_counter() - t0) * 1000.0,
                               step.n_fixations, step.mode)
        if self.toolbox is not None:
            look = self.toolbox.step(gray)
            return FrameAnswer(self.book.assign((look.face,)), look.face.cell, (time.perf_counter() - t0) * 1000.0,
                               look.result.n_fixations, self.method)
        result = self.backend.search(DecodedImage.from_array(gray), self.request)
        faces = self.book.assign(result.faces)
        return FrameAnswer(faces, result.map_cell, (time.perf_counter() - t0) * 1000.0, result.n_fixations, self.method)


def tracker_options(dynamics_file: str | Path | None = None, max_faces: int = 1,
                    acquire_fallback: str = "none", sweep_fixations: int | None = None,
                    detector: str = "cnn", look_every: int | None = None) -> TrackerOptions:
    """The tracker's options for the detector kind ``detector``
    (:func:`~service.eye.tracker_options.detector_options`): the transition model and cut
    threshold chosen on training clips (``chosen`` in a ``digital-eye select-dynamics``
    JSON), or the defaults (a file whose threshold was fitted for another cut score, e.g. one
    written before the sixth session, gives its transition model only);
    ``acquire_fallback="full"`` makes the whole-frame search of (re-)acquisition scan the
    whole image when the eye finds no face; ``sweep_fixations`` replaces the built-in
    looks per swept frame; ``look_every``: a followed face looked at on every n-th frame
    only (:meth:`~service.eye.tracking.TrackerOptions.looking_every`), ``None``: the
    detector's own."""
    kw = {"max_faces": max_faces, "wide": SearchOptions(trace=False, fallback=acquire_fallback)}
    if sweep_fixations is not None:
        kw["sweep_fixations"] = sweep_fixations
    if dynamics_file is None:
        return detector_options(detector, look_every, **kw)
    path = Path(dynamics_file)
    if not path.is_file():
        raise FileNotFoundError(f"no dynamics file {path} (written by digital-eye select-dynamics)")
    chosen = json.loads(path.read_text()).get("chosen")
    if not isinstance(chosen, dict) or "dynamics" not in chosen:
        raise ValueError(f"{path} has no 'chosen' dynamics (is it a select-dynamics JSON?)")
    if chosen.get("cut_score") == CUT_SCORE:  # a threshold fitted for another score means nothing for this one
        kw["cut_threshold"] = float(chosen["cut_threshold"])
    return detector_options(detector, look_every, dynamics=Dynamics.from_dict(chosen["dynamics"]), **kw)


def answer_json(index: int, answer: FrameAnswer) -> dict:
    """One frame of ``digital-eye track``'s JSON: ``{index, ms, faces: [{box, center, probability, track_id}]}``."""
    return {
        "index": index,
        "ms": round(answer.ms, 3),
        "faces": [
            {
                "box": [tf.face.box.x, tf.face.box.y, tf.face.box.w, tf.face.box.h],
                "center": [round(tf.face.center[0], 2), round(tf.face.center[1], 2)],
                "probability": round(float(tf.face.probability), 6),
                "track_id": tf.track_id,
            }
            for tf in answer.faces
        ],
    }
