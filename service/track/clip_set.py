"""Writing and reading a labelled clip set (:mod:`.clips`)::

    DIR/clips.json              the options, the command and one summary per clip
    DIR/SOURCE.md               how the set was made and the terms of its faces
    DIR/clipNNNN/frameNNNNN.jpg the frames (colour JPEG)
    DIR/clipNNNN/labels.json    per frame: index, file, cut (a new scene starts), faces
                                [{id, box [x, y, w, h], center [x, y], size, visible, partial}]
    DIR/clipNNNN.avi            the same frames as an MJPG video (with ``video=True``)
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from tqdm import tqdm

from ..bench.face_paste import read_color
from ..bench.scenes import SPLIT_TEXT, select_faces
from ..fit.dataset import DatasetError, LabelledImage
from .clips import ClipOptions, Segment, segment_starts

INDEX = "clips.json"
LABELS = "labels.json"
VIDEO_FPS = 25


@dataclass(frozen=True)
class Clip:
    """One clip of a set as read back: its frame files and per-frame labels."""

    name: str
    frames: tuple[Path, ...]
    labels: tuple[dict, ...]

    @property
    def cuts(self) -> tuple[int, ...]:
        """Indices of the frames that start a new scene (not the first frame)."""
        return tuple(i for i, f in enumerate(self.labels) if f["cut"])


def _prepare(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(f"{out} is not empty; pass --force to write into it anyway")
    out.mkdir(parents=True, exist_ok=True)


def write_clip(rng: np.random.Generator, options: ClipOptions, pool: Sequence[LabelledImage], out: Path, name: str,
               video: bool = False) -> dict:
    """Render one clip into ``out/name`` (and ``out/name.avi``); returns its summary."""
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("frame*.jpg"):
        old.unlink()
    starts = segment_starts(rng, options.frames, options.cuts) + [options.frames]
    writer = None
    if video:
        writer = cv2.VideoWriter(str(out / f"{name}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), VIDEO_FPS,
                                 (options.width, options.height))
        if not writer.isOpened():
            raise ValueError("OpenCV cannot write MJPG .avi files here; leave out --video")
    frames, sources, next_id = [], [], 1
    digits = max(5, len(str(options.frames)))
    for a, b in zip(starts[:-1], starts[1:]):
        k = int(rng.integers(1, options.faces_per_scene + 1))
        chosen = [pool[int(i)] for i in rng.choice(len(pool), size=k, replace=False)]
        seg = Segment(rng, options, [(read_color(f.path), f) for f in chosen], b - a, next_id)
        sources.append({"first_frame": a, "faces": seg.sources, "backgrounds": list(seg.backgrounds)})
        next_id += k
        for j in range(b - a):
            img, labels = seg.render(j)
            file = f"frame{a + j:0{digits}d}.jpg"
            if not cv2.imwrite(str(folder / file), img, [cv2.IMWRITE_JPEG_QUALITY, options.quality]):
                raise ValueError(f"could not write {folder / file}")
            if writer is not None:
                writer.write(img)
            frames.append({"index": a + j, "file": file, "cut": j == 0 and a > 0,
                           "faces": [lb.to_dict() for lb in labels]})
    if writer is not None:
        writer.release()
    (folder / LABELS).write_text(json.dumps({"clip": name, "width": options.width, "height": options.height,
                                             "frames": frames}, indent=1) + "\n")
    visible = sum(any(f["visible"] for f in fr["faces"]) for fr in frames)
    empty = sum(not any(f["visible"] or f["partial"] for f in fr["faces"]) for fr in frames)
    return {"clip": name, "frames": len(frames), "cuts": len(starts) - 2, "frames_with_a_visible_face": visible,
            "frames_without_faces": empty, "scenes": sources}


def generate_clips(faces: Sequence[LabelledImage], options: ClipOptions, out: str | Path, force: bool = False,
                   progress: bool = False, command: str | None = None, faces_root: str | None = None,
                   video: bool = False) -> list[dict]:
    """Write ``options.n`` clips to ``out`` (see the module docstring); returns their summaries."""
    pool = select_faces(faces, options.split)
    if len(pool) < options.faces_per_scene:
        raise DatasetError(f"split {options.split!r} has too few face images ({len(pool)})")
    out = Path(out)
    _prepare(out, force)
    children = np.random.default_rng(options.seed).spawn(options.n)
    digits = max(4, len(str(options.n)))
    summaries = []
    for i in tqdm(range(options.n), desc="clips", unit="clip", disable=not progress):
        summaries.append(write_clip(children[i], options, pool, out, f"clip{i + 1:0{digits}d}", video))
    options_dict = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(options).items()}
    index = {"command": command, "faces": faces_root, "options": options_dict, "clips": summaries}
    (out / INDEX).write_text(json.dumps(index, indent=1) + "\n")
    (out / "SOURCE.md").write_text(source_markdown(options, summaries, command, faces_root))
    return summaries


def source_markdown(options: ClipOptions, summaries: Sequence[dict], command: str | None, faces_root: str | None) -> str:
    """The SOURCE.md of a clip set."""
    n_frames = sum(s["frames"] for s in summaries)
    lines = [
        "# Synthetic clips: a virtual camera over large scenes with moving real faces",
        "",
        "**Synthetic.** Made by `digital-eye clips` (service/track/clips.py). Each scene is a collage:",
        "scikit-image sample pictures with GENKI faces pasted in, moving on smooth random paths; a",
        "virtual camera pans and zooms over it; hard cuts switch to another scene.",
        "",
    ]
    if command:
        lines += ["## Command", "", f"    {command}", ""]
    lo, hi = options.scene_face_range
    lines += [
        "## Parameters",
        "",
        f"- {options.n} clips of {options.frames} frames at {options.width}x{options.height}, seed {options.seed}, "
        f"up to {options.cuts} cuts per clip, 1-{options.faces_per_scene} faces per scene",
        f"- faces: {faces_root or '(given in code)'}, split `{options.split}` = {SPLIT_TEXT[options.split]}",
        f"- scenes {options.scene_size[0]}x{options.scene_size[1]} px; face sides {lo:.0f}-{hi:.0f} scene px "
        f"(log-uniform), about {options.min_face:.0f}-{options.max_face:.0f} px in the frame; the camera sees "
        f"{options.zoom[0]:.2f}-{options.zoom[1]:.2f} of the scene's width",
        f"- {n_frames} frames; {sum(s['frames_with_a_visible_face'] for s in summaries)} with a whole face in view, "
        f"{sum(s['frames_without_faces'] for s in summaries)} with no face even partly in view",
        "- backgrounds are shared between the train and test splits (only the faces are split): use different seeds",
        "",
        "## Terms",
        "",
        "The faces come from GENKI-SZSL (\"http://mplab.ucsd.edu, The MPLab GENKI Dataset: GENKI-SZSL Subset.\");",
        "the GENKI terms apply to the frames: internal testing/benchmarking only, never commit or re-publish them.",
        "",
    ]
    return "\n".join(lines)


def load_clips(root: str | Path) -> list[Clip]:
    """Every clip of a set written by :func:`generate_clips`, in name order.

    Raises
    ------
    DatasetError
        If ``root`` is not a clip set or a clip's labels name a missing frame.
    """
    root = Path(root)
    if not (root / INDEX).is_file():
        raise DatasetError(f"{root} is not a clip set (no {INDEX}; make one with digital-eye clips)")
    clips = [load_clip(folder) for folder in sorted(p for p in root.iterdir() if p.is_dir() and (p / LABELS).is_file())]
    if not clips:
        raise DatasetError(f"{root} holds no clips")
    return clips


def load_clip(folder: str | Path) -> Clip:
    """One clip of a set (a folder with its frames and :data:`LABELS`).

    Raises
    ------
    DatasetError
        If ``folder`` has no labels, or its labels name a missing frame.
    """
    folder = Path(folder)
    try:
        meta = json.loads((folder / LABELS).read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{folder} is not a labelled clip (no readable {LABELS}: {exc})") from exc
    frames = tuple(folder / f["file"] for f in meta["frames"])
    missing = [f for f in frames if not f.is_file()]
    if missing:
        raise DatasetError(f"{folder}: {len(missing)} labelled frames are missing, e.g. {missing[0].name}")
    return Clip(folder.name, frames, tuple(meta["frames"]))
