"""Face identities from frame to frame: each found face joins the track whose last box it
overlaps most (or whose centre is nearest, within a face size), or starts a new one. Each
track also keeps its box's last velocity, so that a frame answered without a look can move
the faces on (:meth:`TrackBook.predict`)."""

from __future__ import annotations

import dataclasses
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
    """A face being followed: its identity, last box and how many searches it went unseen;
    ``velocity`` is its box centre's step per frame between its last two sightings (pixels,
    ``(dx, dy)``; zero when seen once), ``seen`` the book's frame count at the last sighting."""

    track_id: int
    box: Rect
    missed: int = 0
    velocity: tuple[float, float] = (0.0, 0.0)
    seen: int = 0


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
    (ax, ay), (bx, by) = a.center, b.center
    d = np.hypot(ax - bx, ay - by) / side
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
        self.frame = 0
        """Frames counted so far (:meth:`assign` moves it on)."""

    def reset(self) -> None:
        """Forget every track (a scene cut); identities keep counting up."""
        self.tracks = []

    def rescale(self, sx: float, sy: float) -> None:
        """The frames changed size by ``sx`` (width) and ``sy`` (height): keep each track's
        last box where it is in the picture (scaled, rounded to pixels)."""
        self.tracks = [
            Track(t.track_id, Rect(round(t.box.x * sx), round(t.box.y * sy), max(1, round(t.box.w * sx)),
                                   max(1, round(t.box.h * sy))), t.missed, (t.velocity[0] * sx, t.velocity[1] * sy), t.seen)
            for t in self.tracks
        ]

    def assign(self, faces: tuple[Face, ...], frames: int = 1) -> tuple[TrackedFace, ...]:
        """Give each of this frame's faces a track id and update the tracks (and their
        velocities); ``frames``: frames since the last call (a velocity is a step per frame).
        A face is matched against where each track's velocity has moved its last box since
        it was seen."""
        self.frame += frames
        expected = [self._moved(t, self.frame - t.seen) for t in self.tracks]
        pairs = sorted(
            ((affinity(e, f.box), ti, fi) for ti, e in enumerate(expected) for fi, f in enumerate(faces)),
            reverse=True,
        )
        ids: dict[int, int] = {}
        matched: dict[int, Track] = {}
        used: set[int] = set()
        for score, ti, fi in pairs:
            if score <= 0:
                break
            if ti in used or fi in ids:
                continue
            ids[fi] = self.tracks[ti].track_id
            matched[fi] = self.tracks[ti]
            used.add(ti)
        for fi in range(len(faces)):
            if fi not in ids:
                ids[fi] = self._next_id
                self._next_id += 1
        kept = [dataclasses.replace(t, missed=t.missed + 1) for i, t in enumerate(self.tracks) if i not in used]
        kept = [t for t in kept if t.missed <= self.max_missed]
        self.tracks = [Track(ids[fi], f.box, 0, self._velocity(matched.get(fi), f.box), self.frame)
                       for fi, f in enumerate(faces)] + kept
        return tuple(TrackedFace(f, ids[fi]) for fi, f in enumerate(faces))

    def velocity(self, track_id: int) -> tuple[float, float]:
        """The velocity (pixels per frame) of the track ``track_id``; zero when there is none."""
        return next((t.velocity for t in self.tracks if t.track_id == track_id), (0.0, 0.0))

    def _velocity(self, track: Track | None, box: Rect) -> tuple[float, float]:
        """The step per frame from ``track``'s last box to ``box`` (zero for a new track)."""
        if track is None or self.frame <= track.seen:
            return 0.0, 0.0
        (x0, y0), (x1, y1), n = track.box.center, box.center, self.frame - track.seen
        return (x1 - x0) / n, (y1 - y0) / n

    def predict(self, faces: tuple[TrackedFace, ...], frames: int) -> tuple[TrackedFace, ...]:
        """``faces`` (the answer of the last :meth:`assign`, each with its track) moved on at
        their tracks' velocities to ``frames`` frames after that call: a frame answered
        without a look, eq. 20's prediction of where each face went. The tracks are not
        changed (a prediction is not a sighting).

        Returns
        -------
        tuple of TrackedFace
            Each face with its box and centre shifted (the box rounded to pixels); its
            ``cell`` is left as it was, for the caller to set on its grid.
        """
        by_id = {t.track_id: t for t in self.tracks}
        moved = []
        for tf in faces:
            t = by_id[tf.track_id]
            dx, dy = t.velocity[0] * frames, t.velocity[1] * frames
            face = dataclasses.replace(tf.face, box=self._moved(t, frames),
                                       center=(tf.face.center[0] + dx, tf.face.center[1] + dy))
            moved.append(TrackedFace(face, tf.track_id))
        return tuple(moved)

    @staticmethod
    def _moved(track: Track, frames: int) -> Rect:
        """``track``'s last box moved on at its velocity for ``frames`` frames."""
        dx, dy = track.velocity[0] * frames, track.velocity[1] * frames
        return Rect(round(track.box.x + dx), round(track.box.y + dy), track.box.w, track.box.h)
