"""Labelled video clips: a virtual camera over large labelled scenes, with moving faces and cuts.

A clip is ``frames`` frames split into 1 + ``cuts`` segments by hard cuts. Each segment is
one large scene (``scene_scale`` times the frame on each side): a background mosaic of
scikit-image pictures (:mod:`service.bench.backgrounds`) in which 1..``faces_per_scene``
GENKI faces (the ``scenes`` split rule, :func:`service.bench.scenes.select_faces`) move on
smooth random paths. A virtual camera pans and zooms over the scene on another smooth path;
a frame is the camera's view resized to the frame size. At a cut the camera starts near the
new scene's first face, then wanders, so faces leave the frame and come back.

The labels are exact: a face's centre and side follow the paste (:mod:`service.bench.face_paste`)
and the view's crop and resize (``cv2.resize`` maps pixel edges to pixel edges). A face is
``visible`` when its whole box is inside the frame and ``partial`` when only part of it is.
Everything is drawn from ``numpy.random.default_rng(seed)``, clip ``i`` from its own child
generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from ..bench.backgrounds import MAX_TILES, make_background
from ..bench.face_paste import CONTEXT, face_crop, soft_mask
from ..bench.scenes import MIN_SCENE_SIDE, SPLITS
from ..fit.dataset import LabelledImage

MIN_SEGMENT = 12
"""Fewest frames between two cuts."""
WAYPOINT_FRAMES = (15, 35)
"""A path's waypoints are this many frames apart (uniform)."""


GROUP_GAP = 1.3
"""Grouped faces' centres stay at least this many (mean) face sides apart, side by side."""
GROUP_REACH = 0.4
"""... and at most this share of the narrowest view's width from the first face."""


@dataclass(frozen=True)
class ClipOptions:
    """How to make a set of clips.

    Attributes
    ----------
    width, height : int
        Frame size.
    frames : int
        Frames per clip.
    n : int
        Clips.
    seed : int
    split : {"all", "train", "test"}
        The face split (as ``digital-eye scenes``: ``test`` = the faces the fold-0 models never saw).
    cuts : int
        Hard cuts per clip (fewer if the clip is too short for segments of :data:`MIN_SEGMENT`).
    faces_per_scene : int
        Each scene has 1..this many faces.
    group_faces : bool
        A scene's later faces stay beside its first (a meeting): each keeps a drifting offset
        from it, at least :data:`GROUP_GAP` face sides apart and within :data:`GROUP_REACH`
        of the narrowest view's width, so the faces are in view together most of the time.
        ``False``: every face wanders the whole scene on its own.
    min_face, max_face : float
        Face sides in frame pixels span about this range over the camera's zooms.
    scene_scale : float
        The scene is this many times the frame on each side.
    zoom : (float, float)
        The camera's view is this share of the scene's width (its smallest share shows scene
        pixels 1:1 when ``zoom[0] * scene_scale == 1``).
    face_speed : float
        Largest move of a face between waypoints, in shares of the scene's width.
    camera_speed : float
        Largest pan of the camera between waypoints, in shares of the scene's width.
    look_away : float
        Chance that the camera's next waypoint is a random place in the scene rather than
        near the first face (so faces leave the frame and come back).
    quality : int
        JPEG quality.
    """

    width: int = 1280
    height: int = 720
    frames: int = 90
    n: int = 10
    seed: int = 0
    split: str = "all"
    cuts: int = 2
    faces_per_scene: int = 1
    group_faces: bool = False
    min_face: float = 40.0
    max_face: float = 160.0
    scene_scale: float = 3.0
    zoom: tuple[float, float] = (1 / 3, 0.6)
    face_speed: float = 0.1
    camera_speed: float = 0.3
    look_away: float = 0.4
    quality: int = 90

    def __post_init__(self) -> None:
        if self.width < MIN_SCENE_SIDE or self.height < MIN_SCENE_SIDE:
            raise ValueError(f"frame size {self.width}x{self.height} is too small: each side must be at least {MIN_SCENE_SIDE} px")
        if self.frames < 1 or self.n < 1:
            raise ValueError("--frames and --n must be at least 1")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if self.cuts < 0 or self.faces_per_scene < 1:
            raise ValueError("cuts must be >= 0 and faces_per_scene >= 1")
        if not 0 < self.zoom[0] <= self.zoom[1] <= 1:
            raise ValueError(f"zoom must satisfy 0 < low <= high <= 1, got {self.zoom}")
        if not 0 <= self.look_away <= 1:
            raise ValueError("look_away must be in [0, 1]")
        if self.scene_scale < 1:
            raise ValueError("scene_scale must be >= 1")
        lo, hi = self.scene_face_range
        if not 4 <= lo <= hi or hi > min(self.scene_size) / 2:
            raise ValueError(f"face sides {self.min_face}-{self.max_face} px do not fit these zooms and scene")
        if not 1 <= self.quality <= 100:
            raise ValueError(f"JPEG quality must be 1-100, got {self.quality}")

    @property
    def scene_size(self) -> tuple[int, int]:
        return round(self.width * self.scene_scale), round(self.height * self.scene_scale)

    @property
    def scene_face_range(self) -> tuple[float, float]:
        """Face sides in scene pixels: ``min_face`` at the widest view, ``max_face`` at the
        closest (so frame sides stay within ``[min_face, max_face]``)."""
        k = self.scene_scale
        return self.min_face * self.zoom[1] * k, self.max_face * self.zoom[0] * k


@dataclass(frozen=True)
class FaceLabel:
    """One face in one frame (frame pixels; pixel i covers [i, i + 1))."""

    face_id: int
    cx: float
    cy: float
    size: float
    visible: bool
    partial: bool

    def to_dict(self) -> dict:
        s = self.size
        return {"id": self.face_id, "center": [round(self.cx, 2), round(self.cy, 2)], "size": round(s, 2),
                "box": [round(self.cx - s / 2, 2), round(self.cy - s / 2, 2), round(s, 2), round(s, 2)],
                "visible": self.visible, "partial": self.partial}


def smooth_path(rng: np.random.Generator, frames: int, start: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                max_step: np.ndarray, target: Callable[[int], np.ndarray] | None = None) -> np.ndarray:
    """(frames, d) float64: a path from ``start`` through waypoints (each within ``max_step``
    of the last, clipped to ``[lo, hi]``), eased between them (cosine). A waypoint is a
    random step, or a step towards ``target(frame)`` when given."""
    start = np.asarray(start, float)
    out = np.empty((frames, start.size))
    t, here = 0, np.clip(start, lo, hi)
    while t < frames:
        span = int(rng.integers(WAYPOINT_FRAMES[0], WAYPOINT_FRAMES[1] + 1))
        step = rng.uniform(-1, 1, start.size) * max_step
        if target is not None:
            step = np.clip(target(min(t + span, frames - 1)) - here, -max_step, max_step)
        there = np.clip(here + step, lo, hi)
        k = np.arange(min(span, frames - t))
        w = (1 - np.cos(np.pi * k / span)) / 2
        out[t:t + len(k)] = here + w[:, None] * (there - here)
        t, here = t + len(k), there
    return out


def segment_starts(rng: np.random.Generator, frames: int, cuts: int) -> list[int]:
    """The first frame of each segment (``[0, c1, c2, ...]``), segments >= :data:`MIN_SEGMENT` frames."""
    cuts = min(cuts, frames // MIN_SEGMENT - 1) if frames >= 2 * MIN_SEGMENT else 0
    if cuts <= 0:
        return [0]
    slack = frames - MIN_SEGMENT * (cuts + 1)
    extra = np.sort(rng.integers(0, slack + 1, cuts))
    return [0] + [int(MIN_SEGMENT * (i + 1) + extra[i]) for i in range(cuts)]


class _Sprite:
    """One face scaled for its scene: the colour patch, its alpha and the face centre in it."""

    def __init__(self, image: np.ndarray, face: LabelledImage, side: float) -> None:
        crop, u, v = face_crop(image, face, CONTEXT)
        ch, cw = crop.shape[:2]
        f = side / face.size
        nw, nh = max(1, int(round(cw * f))), max(1, int(round(ch * f)))
        fx, fy = nw / cw, nh / ch
        self.pixels = cv2.resize(crop, (nw, nh), interpolation=cv2.INTER_AREA if f < 1 else cv2.INTER_CUBIC).astype(np.float32)
        self.u, self.v, self.side = u * fx, v * fy, face.size * (fx + fy) / 2
        self.alpha = soft_mask(nh, nw, self.u, self.v, self.side)[:, :, None]

    def paste(self, view: np.ndarray, x0: int, y0: int, cx: float, cy: float) -> tuple[float, float]:
        """Blend into ``view`` (the scene from ``(x0, y0)``) with the face centre near scene
        ``(cx, cy)``; returns the exact centre in scene pixels."""
        px, py = int(round(cx - self.u)), int(round(cy - self.v))
        h, w = self.alpha.shape[:2]
        ax0, ay0 = max(px, x0), max(py, y0)
        ax1, ay1 = min(px + w, x0 + view.shape[1]), min(py + h, y0 + view.shape[0])
        if ax1 > ax0 and ay1 > ay0:
            a = self.alpha[ay0 - py:ay1 - py, ax0 - px:ax1 - px]
            src = self.pixels[ay0 - py:ay1 - py, ax0 - px:ax1 - px]
            region = view[ay0 - y0:ay1 - y0, ax0 - x0:ax1 - x0]
            region[...] = np.clip(np.rint(a * src + (1 - a) * region), 0, 255).astype(np.uint8)
        return px + self.u, py + self.v


class Segment:
    """One scene of a clip: background, faces with their paths, and the camera's path."""

    def __init__(self, rng: np.random.Generator, options: ClipOptions, faces: list[tuple[np.ndarray, LabelledImage]],
                 frames: int, first_id: int) -> None:
        o = options
        sw, sh = o.scene_size
        self.options = o
        self.background, self.backgrounds = make_background(rng, (sw, sh), MAX_TILES)
        lo, hi = o.scene_face_range
        self.sprites = [_Sprite(img, face, math.exp(rng.uniform(math.log(lo), math.log(hi)))) for img, face in faces]
        self.sources = [face.name for _, face in faces]
        self.ids = list(range(first_id, first_id + len(faces)))
        self.paths = []
        for i, sp in enumerate(self.sprites):
            m = sp.side / 2 + 1
            lo_p, hi_p = np.array([m, m]), np.array([sw - m, sh - m])
            if o.group_faces and i > 0:
                self.paths.append(np.clip(self.paths[0] + self._offset(rng, frames, sp.side), lo_p, hi_p))
                continue
            self.paths.append(smooth_path(rng, frames, rng.uniform(lo_p, hi_p), lo_p, hi_p, np.full(2, o.face_speed * sw)))
        z = smooth_path(rng, frames, np.array([rng.uniform(*o.zoom)]), np.array([o.zoom[0]]), np.array([o.zoom[1]]),
                        np.array([(o.zoom[1] - o.zoom[0]) / 2]))[:, 0]
        vw = z * sw
        start = self.paths[0][0] + rng.uniform(-0.25, 0.25, 2) * np.array([vw[0], vw[0] * o.height / o.width])
        self.zoom = z
        size = np.array([sw, sh], float)
        face_path = self.paths[0]

        def aim(t: int) -> np.ndarray:  # mostly at the first face, sometimes away (it leaves the frame)
            if rng.random() < o.look_away:
                return rng.uniform(0, 1, 2) * size
            return face_path[t] + rng.uniform(-0.2, 0.2, 2) * size * o.zoom[0]

        self.center = smooth_path(rng, frames, start, np.zeros(2), size, np.full(2, o.camera_speed * sw), aim)

    def _offset(self, rng: np.random.Generator, frames: int, side: float) -> np.ndarray:
        """(frames, 2): a grouped face's drifting offset from the first face, to its left or
        right (:data:`GROUP_GAP`, :data:`GROUP_REACH`)."""
        o = self.options
        reach = GROUP_REACH * o.zoom[0] * o.scene_size[0]
        gap = min(GROUP_GAP * (self.sprites[0].side + side) / 2, reach)
        lo, hi = np.array([gap, -reach / 3]), np.array([reach, reach / 3])
        path = smooth_path(rng, frames, rng.uniform(lo, hi), lo, hi, np.array([reach / 4, reach / 6]))
        return path * np.array([rng.choice([-1.0, 1.0]), 1.0])

    def render(self, k: int) -> tuple[np.ndarray, list[FaceLabel]]:
        """Frame ``k`` of the segment (BGR uint8) and its face labels."""
        o = self.options
        sw, sh = o.scene_size
        vw = int(round(self.zoom[k] * sw))
        vh = min(sh, int(round(vw * o.height / o.width)))
        x0 = int(np.clip(round(self.center[k][0] - vw / 2), 0, sw - vw))
        y0 = int(np.clip(round(self.center[k][1] - vh / 2), 0, sh - vh))
        view = self.background[y0:y0 + vh, x0:x0 + vw].copy()
        sx, sy = o.width / vw, o.height / vh
        labels = []
        for fid, sp, path in zip(self.ids, self.sprites, self.paths):
            cx, cy = sp.paste(view, x0, y0, *path[k])
            fx, fy, s = (cx - x0) * sx, (cy - y0) * sy, sp.side * (sx + sy) / 2
            inside = s / 2 <= fx <= o.width - s / 2 and s / 2 <= fy <= o.height - s / 2
            touches = -s / 2 < fx < o.width + s / 2 and -s / 2 < fy < o.height + s / 2
            labels.append(FaceLabel(fid, fx, fy, s, inside, touches and not inside))
        shrink = vw > o.width
        frame = cv2.resize(view, (o.width, o.height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        return frame, labels
