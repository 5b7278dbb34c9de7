"""Face identities from frame to frame: each found face joins the track whose last box it
overlaps most (or whose centre is nearest, within a face size), or starts a new one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Rect
from .results import Face

MIN_IOU = 0.1
"""Boxes overlapping at least this much (intersection over union) may be the same face."""
MAX_CENTER_DISTANCE = 1.0
"""Or: centres at most this many face sides (the larger box's) apart."""


@dataclass(frozen=True)
class TrackedFace:
    """A found face and the identity it was given."""

    face: Face
    track_id: int


@dataclass(frozen=True)
class Track:
    """A face being followed: its identity, last box and how many frames it went unseen."""

    track_id: int
    box: Rect
    missed: int = 0


def iou(a: Rect, b: Rect) -> float:
    """Intersection over union of two boxes (0 for disjoint or empty boxes)."""
    w = min(a.x + a.w, b.x + b.w) - max(a.x, b.x)
    h = min(a.y + a.h, b.y + b.h) - max(a.y, b.y)
    if w <= 0 or h <= 0:
        return 0.0
    inter = w * h
    union = a.area + b.area - inter
    return inter / union if union > 0 else 0.0


def affinity(a: Rect, b: Rect) -> float:
    """How well two boxes match: their IoU if at least :data:`MIN_IOU`; else a small score
    falling with centre distance when it is within :data:`MAX_CENTER_DISTANCE` face sides;
    else 0 (no match)."""
    o = iou(a, b)
    if o >= MIN_IOU:
        return 1.0 + o
    side = max(a.w, a.h, b.w, b.h, 1)
    d = np.hypot((a.x + a.w / 2) - (b.x + b.w / 2), (a.y + a.h / 2) - (b.y + b.h / 2)) / side
    return float(1.0 - d / MAX_CENTER_DISTANCE) if d < MAX_CENTER_DISTANCE else 0.0


class TrackBook:
    """The tracks of one video: assigns identities greedily by :func:`affinity`.

    Parameters
    ----------
    max_missed : int
        A track unseen for more than this many frames is forgotten.
    """

    def __init__(self, max_missed: int = 2) -> None:
        if max_missed < 0:
            raise ValueError("max_missed must be >= 0")
        self.max_missed = max_missed
        self.tracks: list[Track] = []
        self._next_id = 1

    def reset(self) -> None:
        """Forget every track (a scene cut); identities keep counting up."""
        self.tracks = []

    def rescale(self, sx: float, sy: float) -> None:
        """The frames changed size by ``sx`` (width) and ``sy`` (height): keep each track's
        last box where it is in the picture (scaled, rounded to pixels)."""
        self.tracks = [
            Track(t.track_id, Rect(round(t.box.x * sx), round(t.box.y * sy), max(1, round(t.box.w * sx)),
                                   max(1, round(t.box.h * sy))), t.missed)
            for t in self.tracks
        ]

    def assign(self, faces: tuple[Face, ...]) -> tuple[TrackedFace, ...]:
        """Give each of this frame's faces a track id and update the tracks."""
        pairs = sorted(
            ((affinity(t.box, f.box), ti, fi) for ti, t in enumerate(self.tracks) for fi, f in enumerate(faces)),
            reverse=True,
        )
        ids: dict[int, int] = {}
        used: set[int] = set()
        for score, ti, fi in pairs:
            if score <= 0:
                break
            if ti in used or fi in ids:
                continue
            ids[fi] = self.tracks[ti].track_id
            used.add(ti)
        for fi in range(len(faces)):
            if fi not in ids:
                ids[fi] = self._next_id
                self._next_id += 1
        kept = [Track(t.track_id, t.box, t.missed + 1) for i, t in enumerate(self.tracks) if i not in used]
        kept = [t for t in kept if t.missed <= self.max_missed]
        self.tracks = [Track(ids[fi], f.box) for fi, f in enumerate(faces)] + kept
        return tuple(TrackedFace(f, ids[fi]) for fi, f in enumerate(faces))
