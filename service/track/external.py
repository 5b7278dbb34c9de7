"""``score-track``: another tracker's per-frame answers scored like ``evaluate-track``'s.

A clip set's labels score any tracker that writes ``digital-eye track``'s JSON, one file per
clip (``ANSWERS/<clip>.json``): ``{"frames": [{"index", "ms", "faces": [{"box": [x, y, w,
h], "center": [x, y], "probability", ...}]}]}``. The hit rule, the false positives on
face-free frames and the frames to re-acquire after a cut are :mod:`.scoring`'s. The grid
error needs a most probable cell where no face is reported; an outside tracker has no belief,
so it is the most probable face's cell, or the grid's centre cell when there is none (the
uninformed guess). The times are the tracker's own ``ms``, measured in its own process:
compare them with ``evaluate-track``'s only as what they are, another run on the same
machine.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import cv2

from ..eye.grid import GRID_SIZE, Grid, Rect
from ..eye.results import Face
from ..eye.tracks import TrackedFace
from .clip_set import Clip
from .methods import FrameAnswer
from .scoring import reacquisition, score_frame, summarize


def read_answers(path: Path, clip: Clip, grid: Grid) -> list[FrameAnswer]:
    """One clip's answers from ``path`` (``digital-eye track``'s JSON), frame by frame.

    Raises
    ------
    ValueError
        If the file is not such a JSON, or does not answer every frame of ``clip`` once.
    """
    try:
        doc = json.loads(path.read_text())
        frames = sorted(doc["frames"], key=lambda f: int(f["index"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a digital-eye track JSON ({exc})") from exc
    if [int(f["index"]) for f in frames] != list(range(len(clip.frames))):
        raise ValueError(f"{path}: answers frames {len(frames)}, the clip {clip.name} has {len(clip.frames)} "
                         "(each index 0..n-1 once)")
    out = []
    for f in frames:
        try:
            out.append(frame_answer(f, grid))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: frame {f['index']}: {exc}") from exc
    return out


def frame_answer(frame: dict, grid: Grid) -> FrameAnswer:
    """One frame's answer (``{"ms", "faces": [...]}``, as ``digital-eye track`` and ``/v1/track``
    write it; a frame answered ``skipped`` has no faces and no time): its most probable face's
    cell, or the grid's centre cell when there is none (the uninformed guess).

    Raises
    ------
    KeyError, TypeError, ValueError
        If a frame that was not skipped lacks its ``ms`` or ``faces``, or a face is malformed.
    """
    skipped = bool(frame.get("skipped"))
    faces = () if skipped else tuple(TrackedFace(_face(face, grid), int(face.get("track_id", 0)))
                                     for face in frame["faces"])
    best = max(faces, key=lambda t: t.face.probability, default=None)
    return FrameAnswer(faces, best.face.cell if best else (grid.n // 2, grid.n // 2),
                       0.0 if skipped else float(frame["ms"]), 0, "answer")


def score_stream(clip: Clip, answers: dict[int, dict], sent: int, grid_size: int = GRID_SIZE) -> dict:
    """The :func:`~service.track.scoring.summarize` of a stream of ``clip``'s frames sent over and
    over (frame ``i`` is the clip's ``i % len``), scored on every frame sent: ``answers`` by
    index, a frame answered ``skipped`` or not at all scored as no face (cuts are not counted:
    the stream's cycles begin with frame 0 again)."""
    grid = Grid(*_frame_size(clip), grid_size)
    n = len(clip.labels)
    return summarize([score_frame(grid, clip.labels[i % n], frame_answer(answers.get(i, {"skipped": True}), grid))
                      for i in range(sent)], [])


def _face(face: dict, grid: Grid) -> Face:
    """A face of ``track``'s JSON (``box: [x, y, w, h]``, ``center: [x, y]``) or of the API's
    (``box: {x, y, w, h}``, ``center: {x, y}``)."""
    x, y, w, h = _numbers(face["box"], "xywh")
    cx, cy = _numbers(face.get("center", (x + w / 2, y + h / 2)), "xy")
    box = Rect(round(x), round(y), round(w), round(h))
    return Face(box, (cx, cy), grid.cell_of(cx, cy), float(face.get("probability", 1.0)))


def _numbers(value: list | dict, keys: str) -> tuple[float, ...]:
    """``value``'s numbers, a list in order or an object by ``keys``."""
    return tuple(float(value[k]) for k in keys) if isinstance(value, dict) else tuple(float(v) for v in value)


def score_answers(clips: Sequence[Clip], answers: Path, grid_size: int = GRID_SIZE) -> dict:
    """The summary of :func:`~service.track.scoring.summarize` for the answers in ``answers``
    (one ``<clip>.json`` per clip).

    Raises
    ------
    FileNotFoundError
        If a clip has no answer file.
    """
    scores, cuts = [], []
    for clip in clips:
        path = answers / f"{clip.name}.json"
        if not path.is_file():
            raise FileNotFoundError(f"no answers for {clip.name}: {path} is missing")
        grid = Grid(*_frame_size(clip), grid_size)
        clip_scores = [score_frame(grid, lab, a) for lab, a in zip(clip.labels, read_answers(path, clip, grid))]
        scores += clip_scores
        cuts += reacquisition(clip, clip_scores)
    return summarize(scores, cuts)


def made_by(clips: Sequence[Clip], answers: Path) -> dict:
    """What the first clip's answer file says made it (its ``method``, ``detector`` and
    ``command``, those it has), to keep beside the scores."""
    if not clips:
        return {}
    try:
        doc = json.loads((answers / f"{clips[0].name}.json").read_text())
    except (OSError, ValueError):
        return {}
    return {k: doc[k] for k in ("method", "detector", "command") if isinstance(doc, dict) and k in doc}


def _frame_size(clip: Clip) -> tuple[int, int]:
    """The clip's ``(width, height)``, from its first frame."""
    img = cv2.imread(str(clip.frames[0]), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError(f"cannot read {clip.frames[0]}")
    return img.shape[1], img.shape[0]
