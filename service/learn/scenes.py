"""Large labelled scenes: one real face pasted into a large real background.

A benchmark set for the search at sizes the paper never saw (1920x1080, 4000x3000...). Each
scene is a mosaic of 1-4 scikit-image sample pictures (no people in them), scaled, mirror-tiled,
cropped and flipped to the frame, with ONE labelled face from a face dataset (GENKI-SZSL) pasted
at a random place and size through a soft elliptical mask. The output is a dataset in the
project's format (``images/`` + ``labels.csv``, see ``../shared/datasets/README.md``), so
:func:`.dataset.load_dataset` reads it.

Coordinates follow the label convention of :class:`.dataset.LabelledImage`: pixel ``i`` covers
``[i, i + 1)``, so a face box of side ``s`` at column ``x`` has its centre at ``x + s / 2``.
``cv2.resize`` maps pixel edges to pixel edges, so scaling by ``f`` maps ``x`` to ``x * f``
exactly, and the recorded labels are where the face really is.

Everything is drawn from ``numpy.random.default_rng(seed)``; the same options give the same
bytes. Scene ``i`` has its own child generator, so a set of ``n`` scenes is a prefix of a set of
``n + k`` scenes with the same seed and faces.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from tqdm import tqdm

from .dataset import DatasetError, LabelledImage, fold_assignment

#: scikit-image sample pictures used as backgrounds: they load offline and show no people
#: (``astronaut`` and ``camera`` are left out on purpose).
BACKGROUNDS: tuple[str, ...] = (
    "brick", "grass", "gravel", "coffee", "chelsea", "clock", "coins", "horse",
    "hubble_deep_field", "immunohistochemistry", "moon", "retina", "rocket", "text", "cell", "page",
)

SPLITS = ("all", "train", "test")
#: the held-out face fold: fold 0 of the 7 folds ``digital-eye fit`` makes with its default seed 0
TEST_FOLDS, TEST_FOLD_SEED, TEST_FOLD = 7, 0, 0
LABEL_HEADER = ("file", "cx", "cy", "size", "width", "height")


@dataclass(frozen=True)
class SceneOptions:
    """How to make a set of scenes.

    Attributes
    ----------
    width, height : int
        Frame size in pixels (each at least 64).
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
    context: float = 2.0
    max_tiles: int = 4
    quality: int = 90

    def __post_init__(self) -> None:
        if self.width < 64 or self.height < 64:
            raise ValueError(f"scene size {self.width}x{self.height} is too small: each side must be at least 64 px")
        if self.n < 1:
            raise ValueError(f"--n must be at least 1, got {self.n}")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if not 1 <= self.quality <= 100:
            raise ValueError(f"JPEG quality must be 1-100, got {self.quality}")
        if self.min_face < 4:
            raise ValueError(f"min_face must be at least 4 px, got {self.min_face}")
        if self.max_face is not None and not self.min_face <= self.max_face <= min(self.width, self.height) - 2:
            raise ValueError(f"max_face must be in [min_face, short side - 2] = [{self.min_face}, "
                             f"{min(self.width, self.height) - 2}], got {self.max_face}")
        if self.context < 1:
            raise ValueError(f"context must be at least 1 face side, got {self.context}")
        if not 1 <= self.max_tiles <= 4:
            raise ValueError(f"max_tiles must be 1-4, got {self.max_tiles}")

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


def parse_size(text: str, min_side: int = 64, option: str = "--size") -> tuple[int, int]:
    """``"1920x1080"`` -> ``(1920, 1080)``; ``ValueError`` naming ``option`` if malformed or
    a side is below ``min_side`` px."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"{option} must be WIDTHxHEIGHT, e.g. 1920x1080, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < min_side or h < min_side:
        raise ValueError(f"{option} {w}x{h} is too small: each side must be at least {min_side} px")
    return w, h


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


@lru_cache(maxsize=None)
def background_picture(name: str) -> np.ndarray:
    """(H, W, 3) uint8 BGR: one scikit-image sample picture (grey ones copied to 3 channels)."""
    if name not in BACKGROUNDS:
        raise ValueError(f"unknown background {name!r}; choose from {', '.join(BACKGROUNDS)}")
    try:
        from skimage import data
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ValueError("scenes need scikit-image for the backgrounds: pip install scikit-image") from exc
    img = np.asarray(getattr(data, name)())
    if img.dtype == bool:
        img = img.astype(np.uint8) * 255
    img = img.astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGR)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    img.setflags(write=False)
    return img


def _split_frame(rng: np.random.Generator, w: int, h: int, k: int) -> list[tuple[int, int, int, int]]:
    """``k`` rectangles ``(x, y, w, h)`` tiling a ``w x h`` frame by random guillotine cuts."""
    rects = [(0, 0, w, h)]
    while len(rects) < k:
        i = int(np.argmax([r[2] * r[3] for r in rects]))  # cut the largest piece
        x, y, rw, rh = rects.pop(i)
        if rw >= rh:
            c = int(round(rw * rng.uniform(0.3, 0.7)))
            rects[i:i] = [(x, y, c, rh), (x + c, y, rw - c, rh)]
        else:
            c = int(round(rh * rng.uniform(0.3, 0.7)))
            rects[i:i] = [(x, y, rw, c), (x, y + c, rw, rh - c)]
    return rects


def fill(rng: np.random.Generator, picture: np.ndarray, w: int, h: int) -> np.ndarray:
    """(h, w, 3) uint8: ``picture`` scaled by a random factor, mirror-tiled, cropped, flipped.

    The scale is log-uniform in [0.5, 2] times the size of the region's long side over the
    picture's long side, so a picture fills about 0.5-2 times the region before tiling.
    """
    ph, pw = picture.shape[:2]
    s = max(w, h) / max(pw, ph) * math.exp(rng.uniform(math.log(0.5), math.log(2.0)))
    sw, sh = max(1, int(round(pw * s))), max(1, int(round(ph * s)))
    img = cv2.resize(picture, (sw, sh), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    if sw < w or sh < h:  # mirror-tile (no seams) up to the region's size
        img = np.pad(img, ((0, max(0, h - sh)), (0, max(0, w - sw)), (0, 0)), mode="symmetric")
    y0 = int(rng.integers(0, img.shape[0] - h + 1))
    x0 = int(rng.integers(0, img.shape[1] - w + 1))
    img = img[y0:y0 + h, x0:x0 + w]
    if rng.random() < 0.5:
        img = img[:, ::-1]
    if rng.random() < 0.5:
        img = img[::-1]
    return img


def make_background(rng: np.random.Generator, size: tuple[int, int],
                    max_tiles: int = 4) -> tuple[np.ndarray, tuple[str, ...]]:
    """A background for one scene.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : (int, int)
        ``(width, height)``.
    max_tiles : int
        A mosaic of 1..``max_tiles`` different pictures, cut at random.

    Returns
    -------
    (H, W, 3) uint8 BGR image, and the names of the pictures used (one per tile).
    """
    w, h = size
    k = int(rng.integers(1, max_tiles + 1))
    names = tuple(str(BACKGROUNDS[i]) for i in rng.choice(len(BACKGROUNDS), size=k, replace=False))
    out = np.empty((h, w, 3), np.uint8)
    for (x, y, rw, rh), name in zip(_split_frame(rng, w, h, k), names):
        out[y:y + rh, x:x + rw] = fill(rng, background_picture(name), rw, rh)
    return out, names


def face_crop(image: np.ndarray, face: LabelledImage, context: float = 2.0) -> tuple[np.ndarray, float, float]:
    """The square of side ``context * face.size`` around the face, clipped to the image.

    Parameters
    ----------
    image : (H, W, 3) uint8
        The face source image (``face.path`` decoded).

    Returns
    -------
    crop : (h, w, 3) uint8
    u, v : float
        The face centre in crop coordinates.
    """
    half = context * face.size / 2
    x0, y0 = max(0, math.floor(face.cx - half)), max(0, math.floor(face.cy - half))
    x1 = min(image.shape[1], math.ceil(face.cx + half))
    y1 = min(image.shape[0], math.ceil(face.cy + half))
    if x1 <= x0 or y1 <= y0:
        raise DatasetError(f"{face.path}: the label ({face.cx}, {face.cy}) is outside the image")
    return image[y0:y1, x0:x1], face.cx - x0, face.cy - y0


def soft_mask(h: int, w: int, u: float, v: float, side: float) -> np.ndarray:
    """(h, w) float32 alpha in [0, 1]: a feathered ellipse around the face at ``(u, v)``.

    Opaque inside about 0.55 of the ellipse (semi-axes 0.95 and 1.0 face sides), fading to 0
    at its rim with a smoothstep, and also fading to 0 within 0.2 face sides of the crop's
    edges, so no straight edge of the crop shows.
    """
    x = (np.arange(w, dtype=np.float32) + 0.5 - u) / (0.95 * side)
    y = (np.arange(h, dtype=np.float32) + 0.5 - v) / (1.0 * side)
    r = np.sqrt(x[None, :] ** 2 + y[:, None] ** 2)
    t = np.clip((1.0 - r) / 0.45, 0.0, 1.0)
    alpha = t * t * (3 - 2 * t)
    ramp = max(1.0, 0.2 * side)
    ex = np.minimum(np.arange(w) + 0.5, w - np.arange(w) - 0.5) / ramp
    ey = np.minimum(np.arange(h) + 0.5, h - np.arange(h) - 0.5) / ramp
    edge = np.clip(np.minimum(ex[None, :], ey[:, None]), 0.0, 1.0).astype(np.float32)
    return alpha * edge


def paste_face(rng: np.random.Generator, scene: np.ndarray, image: np.ndarray, face: LabelledImage,
               side: float, context: float = 2.0) -> tuple[float, float, float]:
    """Paste the face of ``image`` into ``scene`` (in place) at a random place, face side ``side``.

    Parameters
    ----------
    rng : numpy.random.Generator
    scene : (H, W, 3) uint8
        Modified in place.
    image : (h, w, 3) uint8
        The face source, labelled by ``face``.
    side : float
        Target face side in scene pixels (at most the frame's short side).

    Returns
    -------
    cx, cy, size : float
        Where the face is in ``scene``: the face box lies fully inside the frame.
    """
    H, W = scene.shape[:2]
    crop, u, v = face_crop(image, face, context)
    ch, cw = crop.shape[:2]
    f = side / face.size
    nw, nh = max(1, int(round(cw * f))), max(1, int(round(ch * f)))
    fx, fy = nw / cw, nh / ch  # the scale actually applied (edge-aligned, see module doc)
    big = cv2.resize(crop, (nw, nh), interpolation=cv2.INTER_AREA if f < 1 else cv2.INTER_CUBIC)
    u, v, s = u * fx, v * fy, face.size * (fx + fy) / 2
    # integer offset (px, py) with the face box [px + u - s/2, px + u + s/2] inside [0, W]
    lo_x, hi_x = math.ceil(s / 2 - u), math.floor(W - s / 2 - u)
    lo_y, hi_y = math.ceil(s / 2 - v), math.floor(H - s / 2 - v)
    if hi_x < lo_x or hi_y < lo_y:
        raise ValueError(f"a face of side {s:.1f} px does not fit in a {W}x{H} frame")
    px, py = int(rng.integers(lo_x, hi_x + 1)), int(rng.integers(lo_y, hi_y + 1))
    alpha = soft_mask(nh, nw, u, v, s)
    # the part of the pasted patch that falls inside the frame
    sx0, sy0 = max(0, -px), max(0, -py)
    sx1, sy1 = min(nw, W - px), min(nh, H - py)
    a = alpha[sy0:sy1, sx0:sx1, None]
    region = scene[py + sy0:py + sy1, px + sx0:px + sx1]
    blend = a * big[sy0:sy1, sx0:sx1].astype(np.float32) + (1 - a) * region.astype(np.float32)
    region[...] = np.clip(np.rint(blend), 0, 255).astype(np.uint8)
    return px + u, py + v, s


def read_color(path: str | Path) -> np.ndarray:
    """Decode an image file to (H, W, 3) uint8 BGR (EXIF orientation applied, like ``read_gray``)."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"cannot read image {path}")
    return img


def _prepare(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise ValueError(f"{out} is not empty; pass --force to write into it anyway")
        for old in (out / "images").glob("scene*.jpg"):  # only our own files: no stale scenes
            old.unlink()
    (out / "images").mkdir(parents=True, exist_ok=True)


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
    with (out / "labels.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(LABEL_HEADER)
        w.writerows(sc.row() for sc in scenes)
    with (out / "sources.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(("file", "face_source", "backgrounds"))
        w.writerows((sc.file, sc.source, ";".join(sc.backgrounds)) for sc in scenes)
    (out / "SOURCE.md").write_text(source_markdown(options, scenes, faces_root, command, len(faces), len(pool)))
    return scenes


def _skimage_version() -> str:
    try:
        import skimage
    except ImportError:  # pragma: no cover
        return "?"
    return skimage.__version__


def source_markdown(options: SceneOptions, scenes: Sequence[Scene], faces_root: str | Path | None = None,
                    command: str | None = None, n_faces: int | None = None, n_pool: int | None = None) -> str:
    """The SOURCE.md text of a scene set."""
    lo, hi = options.face_range
    sizes = np.array([s.size for s in scenes])
    split = {
        "all": "all face images",
        "test": ("only fold 0 of the 7 folds `digital-eye fit` holds out (its default --fold-seed 0): "
                 "the rows are put in the order `default_rng(0).permutation(n)` and that list is split by "
                 f"`fold_assignment(n, {TEST_FOLDS}, seed={TEST_FOLD_SEED}) == {TEST_FOLD}`; for GENKI-SZSL "
                 "(n = 3,500) these are the 500 images the `fold-0` models never saw (their `held_out` list)"),
        "train": ("only the other 6 folds of that assignment (for GENKI-SZSL the 3,000 images the `fold-0` "
                  "models were fitted on)"),
    }[options.split]
    lines = [
        "# Synthetic scenes: one real face in a large real background",
        "",
        "**Synthetic.** Made by `digital-eye scenes` (service/learn/scenes.py). Every image is a",
        "collage: a background built from scikit-image sample pictures with ONE face cut out of a",
        "face dataset pasted into it. These are not photographs of real scenes.",
        "",
    ]
    if command:
        lines += ["## Command", "", f"    {command}", ""]
    lines += [
        "## Parameters",
        "",
        f"- frame: {options.width}x{options.height} px, {options.n} scenes, seed {options.seed}, JPEG quality {options.quality}",
        f"- faces: {faces_root if faces_root is not None else '(given in code)'}"
        + (f", {n_faces} images in the dataset" if n_faces is not None else "")
        + (f", {n_pool} in the split" if n_pool is not None else ""),
        f"- face split: `{options.split}` = {split}",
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
    ]
    return "\n".join(lines)
