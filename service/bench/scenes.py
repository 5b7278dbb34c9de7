"""Large labelled scenes: one real face pasted into a large real background.

A benchmark set for the search at sizes the paper never saw (1920x1080, 4000x3000...). Each
scene is a mosaic of 1-4 scikit-image sample pictures (no people in them), scaled, mirror-tiled,
cropped and flipped to the frame, with ONE labelled face from a face dataset (GENKI-SZSL) pasted
at a random place and size through a soft elliptical mask. The output is a dataset in the
project's format (``images/`` + ``labels.csv``, see ``../shared/datasets/README.md``), so
:func:`~service.fit.dataset.load_dataset` reads it. The backgrounds are made in
:mod:`.backgrounds`, the face is pasted by :mod:`.face_paste`; this module chooses the faces
and writes the set.

Coordinates follow the label convention of :class:`~service.fit.dataset.LabelledImage`: pixel
``i`` covers ``[i, i + 1)``, so a face box of side ``s`` at column ``x`` has its centre at
``x + s / 2``; the recorded labels are where the face really is (see :mod:`.face_paste`).

Everything is drawn from ``numpy.random.default_rng(seed)``; the same options give the same
bytes. Scene ``i`` has its own child generator, so a set of ``n`` scenes is a prefix of a set of
``n + k`` scenes with the same seed and faces.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from tqdm import tqdm

from ..fit.dataset import DatasetError, LabelledImage, fold_assignment
from .backgrounds import BACKGROUNDS, MAX_TILES, make_background
from .face_paste import CONTEXT, paste_face, read_color

SPLITS = ("all", "train", "test")
#: the held-out face fold: fold 0 of the 7 folds ``digital-eye fit`` makes with its default seed 0
TEST_FOLDS, TEST_FOLD_SEED, TEST_FOLD = 7, 0, 0
LABEL_HEADER = ("file", "cx", "cy", "size", "width", "height")
MIN_SCENE_SIDE = 64
"""Smallest frame side (px)."""
MIN_FACE_SIDE = 4
"""Smallest face side (px) a scene may ask for."""


@dataclass(frozen=True)
class SceneOptions:
    """How to make a set of scenes.

    Attributes
    ----------
    width, height : int
        Frame size in pixels (each at least :data:`MIN_SCENE_SIDE`).
    n : int
        Number of scenes (at least 1).
    seed : int
        Seed for backgrounds, face choice, face size and position.
    split : {"all", "train", "test"}
        Which faces to use: ``test`` is the fold the fitted ``fold-0`` models never saw,
        ``train`` the other six folds (see :func:`select_faces`).
    min_face : float
        Smallest face side in scene pixels.
    max_face : float, optional
        Largest face side; default one third of the frame's short side (never below
        ``min_face``). Sides are log-uniform in ``[min_face, max_face]``.
    context : float
        Side of the square cut around the face, in face sides (clipped to the source image).
    max_tiles : int
        Backgrounds are a mosaic of 1..``max_tiles`` pictures.
    quality : int
        JPEG quality, 1-100.
    """

    width: int = 1920
    height: int = 1080
    n: int = 100
    seed: int = 0
    split: str = "all"
    min_face: float = 24.0
    max_face: float | None = None
    context: float = CONTEXT
    max_tiles: int = MAX_TILES
    quality: int = 90

    def __post_init__(self) -> None:
        if self.width < MIN_SCENE_SIDE or self.height < MIN_SCENE_SIDE:
            raise ValueError(f"scene size {self.width}x{self.height} is too small: each side must be at least {MIN_SCENE_SIDE} px")
        if self.n < 1:
            raise ValueError(f"--n must be at least 1, got {self.n}")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if not 1 <= self.quality <= 100:
            raise ValueError(f"JPEG quality must be 1-100, got {self.quality}")
        if self.min_face < MIN_FACE_SIDE:
            raise ValueError(f"min_face must be at least {MIN_FACE_SIDE} px, got {self.min_face}")
        if self.max_face is not None and not self.min_face <= self.max_face <= min(self.width, self.height) - 2:
            raise ValueError(f"max_face must be in [min_face, short side - 2] = [{self.min_face}, "
                             f"{min(self.width, self.height) - 2}], got {self.max_face}")
        if self.context < 1:
            raise ValueError(f"context must be at least 1 face side, got {self.context}")
        if not 1 <= self.max_tiles <= MAX_TILES:
            raise ValueError(f"max_tiles must be 1-{MAX_TILES}, got {self.max_tiles}")

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``."""
        return self.width, self.height

    @property
    def face_range(self) -> tuple[float, float]:
        """``(min_face, max_face)`` with the default maximum filled in."""
        top = self.max_face if self.max_face is not None else min(self.width, self.height) / 3
        return self.min_face, max(self.min_face, top)


@dataclass(frozen=True)
class Scene:
    """One generated scene: its labels.csv row plus where it came from."""

    file: str
    cx: float
    cy: float
    size: float
    width: int
    height: int
    source: str = ""
    backgrounds: tuple[str, ...] = ()

    def row(self) -> tuple[str, float, float, float, int, int]:
        """The ``labels.csv`` row."""
        return (self.file, self.cx, self.cy, self.size, self.width, self.height)


def held_out_mask(n: int) -> np.ndarray:
    """(n,) bool over a dataset's labels.csv rows: the faces held out of the ``fold-0`` models.

    ``digital-eye fit`` (``cmd_fit``) first puts the rows in the seeded order
    ``default_rng(fold_seed).permutation(n)`` and then assigns that list to folds with
    ``fold_assignment(n, 7, fold_seed)``; with the default ``fold_seed=0`` fold 0 is the
    ``held_out`` list of ``models/genki-haar/folds/fold-0``. This is the same rule, mapped back
    to labels.csv order.
    """
    order = np.random.default_rng(TEST_FOLD_SEED).permutation(n)
    mask = np.zeros(n, bool)
    mask[order] = fold_assignment(n, TEST_FOLDS, TEST_FOLD_SEED) == TEST_FOLD
    return mask


def select_faces(faces: Sequence[LabelledImage], split: str) -> list[LabelledImage]:
    """The face sources of one split, in labels.csv order: ``test`` = :func:`held_out_mask`,
    ``train`` = the rest, ``all`` = every row."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    if split == "all":
        return list(faces)
    test = held_out_mask(len(faces))
    keep = test if split == "test" else ~test
    return [f for f, k in zip(faces, keep) if k]


def _prepare(out: Path, force: bool) -> None:
    """Make ``out/images``; refuse a non-empty ``out`` unless ``force`` (then drop old scenes)."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise ValueError(f"{out} is not empty; pass --force to write into it anyway")
        for old in (out / "images").glob("scene*.jpg"):  # only our own files: no stale scenes
            old.unlink()
    (out / "images").mkdir(parents=True, exist_ok=True)


def _write_tables(out: Path, scenes: Sequence[Scene]) -> None:
    """``labels.csv`` (the dataset format) and ``sources.csv`` (what each scene was made of)."""
    with (out / "labels.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(LABEL_HEADER)
        w.writerows(sc.row() for sc in scenes)
    with (out / "sources.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(("file", "face_source", "backgrounds"))
        w.writerows((sc.file, sc.source, ";".join(sc.backgrounds)) for sc in scenes)


def generate_scenes(faces: Sequence[LabelledImage], options: SceneOptions, out: str | Path,
                    force: bool = False, progress: bool = False, command: str | None = None,
                    faces_root: str | Path | None = None) -> list[Scene]:
    """Write ``options.n`` scenes to ``out`` as a dataset (images/, labels.csv, sources.csv, SOURCE.md).

    Parameters
    ----------
    faces : sequence of LabelledImage
        The whole face dataset in labels.csv order (the split is taken here).
    options : SceneOptions
    out : path
        Created if missing; must be empty unless ``force``.
    force : bool
        Write into a non-empty folder (old ``images/scene*.jpg`` are removed first).
    progress : bool
        Show a tqdm bar.
    command, faces_root : str, optional
        The command line and face dataset folder, for SOURCE.md.

    Returns
    -------
    list of Scene, in file order.
    """
    pool = select_faces(faces, options.split)
    if not pool:
        raise DatasetError(f"no face images in split {options.split!r}")
    out = Path(out)
    _prepare(out, force)
    root = np.random.default_rng(options.seed)
    order = root.permutation(len(pool))  # faces without repeats until the pool is used up
    children = root.spawn(options.n)
    lo, hi = options.face_range
    digits = max(4, len(str(options.n)))
    scenes: list[Scene] = []
    for i in tqdm(range(options.n), desc="scenes", unit="scene", disable=not progress):
        rng = children[i]
        background, names = make_background(rng, options.size, options.max_tiles)
        face = pool[int(order[i % len(pool)])]
        side = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        cx, cy, s = paste_face(rng, background, read_color(face.path), face, side, options.context)
        name = f"scene{i + 1:0{digits}d}.jpg"
        if not cv2.imwrite(str(out / "images" / name), background, [cv2.IMWRITE_JPEG_QUALITY, options.quality]):
            raise ValueError(f"could not write {out / 'images' / name}")
        scenes.append(Scene(name, round(cx, 3), round(cy, 3), round(s, 3), options.width, options.height,
                            face.name, names))
    _write_tables(out, scenes)
    (out / "SOURCE.md").write_text(source_markdown(options, scenes, faces_root, command, len(faces), len(pool)))
    return scenes


def _skimage_version() -> str:
    """scikit-image's version, for SOURCE.md (``?`` without it)."""
    try:
        import skimage
    except ImportError:  # pragma: no cover
        return "?"
    return skimage.__version__


SPLIT_TEXT = {
    "all": "all face images",
    "test": ("only fold 0 of the 7 folds `digital-eye fit` holds out (its default --fold-seed 0): "
             "the rows are put in the order `default_rng(0).permutation(n)` and that list is split by "
             f"`fold_assignment(n, {TEST_FOLDS}, seed={TEST_FOLD_SEED}) == {TEST_FOLD}`; for GENKI-SZSL "
             "(n = 3,500) these are the 500 images the `fold-0` models never saw (their `held_out` list)"),
    "train": ("only the other 6 folds of that assignment (for GENKI-SZSL the 3,000 images the `fold-0` "
              "models were fitted on)"),
}
"""SOURCE.md's description of each face split."""

FILES_AND_TERMS = (
    "## Files",
    "",
    "- `images/sceneNNNN.jpg`: the scenes (colour JPEG, no EXIF).",
    "- `labels.csv`: `file,cx,cy,size,width,height`, the pasted face's centre and square side in",
    "  scene pixels (pixel i covers [i, i+1)); the label is exactly where the scaled face was pasted.",
    "- `sources.csv`: `file,face_source,backgrounds`: which face image and which pictures each scene used.",
    "",
    "## Terms",
    "",
    "The faces come from GENKI-SZSL; acknowledge it in anything published:",
    '"http://mplab.ucsd.edu, The MPLab GENKI Dataset: GENKI-SZSL Subset."',
    "The scenes contain GENKI photos of real people: the GENKI terms apply to them (internal",
    "testing/benchmarking; don't commit them to the repository or re-publish them).",
    "The backgrounds are scikit-image's sample data; see the `skimage.data` documentation for",
    "each picture's source and licence.",
    "",
)
"""The end of every SOURCE.md: the files and the terms of the faces and backgrounds."""


def _parameter_lines(options: SceneOptions, scenes: Sequence[Scene], faces_root: str | Path | None,
                     n_faces: int | None, n_pool: int | None) -> list[str]:
    """SOURCE.md's "Parameters" section: how the set was made, and the face sides achieved."""
    lo, hi = options.face_range
    sizes = np.array([s.size for s in scenes])
    return [
        "## Parameters",
        "",
        f"- frame: {options.width}x{options.height} px, {options.n} scenes, seed {options.seed}, JPEG quality {options.quality}",
        f"- faces: {faces_root if faces_root is not None else '(given in code)'}"
        + (f", {n_faces} images in the dataset" if n_faces is not None else "")
        + (f", {n_pool} in the split" if n_pool is not None else ""),
        f"- face split: `{options.split}` = {SPLIT_TEXT[options.split]}",
        "- face choice: a seeded random permutation of the split's images, no repeats until it is used up",
        f"- face cut: a square of {options.context:g} face sides around the label, clipped to the source image",
        f"- face side in the scene: log-uniform in [{lo:.1f}, {hi:.1f}] px"
        + (" (one third of the short side)" if options.max_face is None else ""),
        "- face position: uniform over the integer paste offsets that keep the whole face box inside the frame",
        "- blending: alpha = smoothstep-feathered ellipse around the face (semi-axes 0.95 x 1.0 face sides),",
        "  also faded to 0 near the cut's edges, so no rectangle edge shows",
        f"- backgrounds: a mosaic of 1-{options.max_tiles} different pictures from scikit-image's `skimage.data` "
        f"({', '.join(BACKGROUNDS)}), each scaled by a random factor, mirror-tiled, randomly cropped and "
        "flipped; grey pictures copied to 3 channels. No people (astronaut and camera are excluded).",
        "- **Backgrounds are shared between train and test scene sets**: the same pictures are used for",
        "  every split, and the same seed gives the same backgrounds; only the faces are split (use",
        "  different seeds for a train and a test set).",
        f"- made with numpy {np.__version__}, OpenCV {cv2.__version__}, scikit-image {_skimage_version()} "
        "(the same options and versions give the same bytes)",
        f"- achieved face sides: min {sizes.min():.1f}, median {np.median(sizes):.1f}, max {sizes.max():.1f} px",
        "",
    ]


def source_markdown(options: SceneOptions, scenes: Sequence[Scene], faces_root: str | Path | None = None,
                    command: str | None = None, n_faces: int | None = None, n_pool: int | None = None) -> str:
    """The SOURCE.md text of a scene set.

    Parameters
    ----------
    options : SceneOptions
    scenes : sequence of Scene
        The scenes written (for the achieved face sides).
    faces_root : str or path, optional
        The face dataset folder, as recorded (relative, see :func:`service.commandline.relative_path`).
    command : str, optional
        The command line that made the set.
    n_faces, n_pool : int, optional
        Images in the face dataset and in its split.
    """
    lines = [
        "# Synthetic scenes: one real face in a large real background",
        "",
        "**Synthetic.** Made by `digital-eye scenes` (service/bench/scenes.py). Every image is a",
        "collage: a background built from scikit-image sample pictures with ONE face cut out of a",
        "face dataset pasted into it. These are not photographs of real scenes.",
        "",
    ]
    if command:
        lines += ["## Command", "", f"    {command}", ""]
    lines += _parameter_lines(options, scenes, faces_root, n_faces, n_pool)
    lines += FILES_AND_TERMS
    return "\n".join(lines)
