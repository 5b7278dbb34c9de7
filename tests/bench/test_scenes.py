"""``digital-eye scenes``: large synthetic scenes with one pasted, labelled face.

All but the last two tests use a fake face dataset made from ``skimage.data.astronaut``
(Eileen Collins' face, OpenCV's haar cascade finds it at x=177 y=66 w=h=97 in the 512x512
picture); the GENKI ones skip, saying why, when ../shared/datasets is absent.
"""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from skimage import data as skimage_data  # a declared test dependency: missing is an error, not a skip

from service.bench.backgrounds import BACKGROUNDS, make_background
from service.bench.face_paste import paste_face
from service.bench.scenes import SceneOptions, generate_scenes, held_out_mask, select_faces
from service.commandline import parse_size
from service.fit.dataset import DatasetError, LabelledImage, load_dataset

REPO = Path(__file__).resolve().parents[2]
GENKI = REPO.parent / "shared" / "datasets" / "genki_szsl"
# the astronaut's face in the 256x256 cut [0:256, 100:356] of the picture
FACE_CX, FACE_CY, FACE_SIZE = 177 + 48.5 - 100, 66 + 48.5, 97.0
N_FAKE = 14  # two in the test fold


@pytest.fixture(scope="module")
def faces(tmp_path_factory) -> Path:
    """A dataset folder of N_FAKE copies of the astronaut's face (distinct file names)."""
    root = tmp_path_factory.mktemp("faces")
    (root / "images").mkdir()
    bgr = cv2.cvtColor(skimage_data.astronaut()[0:256, 100:356], cv2.COLOR_RGB2BGR)
    with (root / "labels.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["file", "cx", "cy", "size", "width", "height"])
        for i in range(N_FAKE):
            cv2.imwrite(str(root / "images" / f"face{i:02d}.jpg"), bgr, [cv2.IMWRITE_JPEG_QUALITY, 95])
            w.writerow([f"face{i:02d}.jpg", FACE_CX, FACE_CY, FACE_SIZE, 256, 256])
    return root


OPTS = SceneOptions(width=320, height=240, n=3, seed=7)


def test_scenes_are_a_dataset_with_the_face_inside_and_in_the_size_range(faces, tmp_path):
    out = tmp_path / "scenes"
    scenes = generate_scenes(load_dataset(faces), OPTS, out)
    assert (out / "labels.csv").read_text().splitlines()[0] == "file,cx,cy,size,width,height"
    items = load_dataset(out)
    assert [it.name for it in items] == ["scene0001.jpg", "scene0002.jpg", "scene0003.jpg"]
    lo, hi = OPTS.face_range
    assert (lo, hi) == (24.0, 80.0)
    for it, sc in zip(items, scenes):
        assert (it.cx, it.cy, it.size) == (sc.cx, sc.cy, sc.size)
        img = cv2.imread(str(it.path), cv2.IMREAD_UNCHANGED)
        assert img.shape == (240, 320, 3) and (it.width, it.height) == (320, 240)
        assert lo - 0.5 <= it.size <= hi + 0.5
        assert it.size / 2 <= it.cx <= 320 - it.size / 2 and it.size / 2 <= it.cy <= 240 - it.size / 2
        assert set(sc.backgrounds) <= set(BACKGROUNDS) and sc.source.startswith("face")
    note = (out / "SOURCE.md").read_text()
    assert "http://mplab.ucsd.edu, The MPLab GENKI Dataset: GENKI-SZSL Subset." in note
    assert "Synthetic" in note and "shared between train and test" in note
    assert len((out / "sources.csv").read_text().splitlines()) == 4


def test_same_options_give_the_same_bytes_and_fewer_scenes_a_prefix(faces, tmp_path):
    items = load_dataset(faces)
    generate_scenes(items, OPTS, tmp_path / "a")
    generate_scenes(items, OPTS, tmp_path / "b")
    generate_scenes(items, SceneOptions(width=320, height=240, n=2, seed=7), tmp_path / "c")
    for name in ("labels.csv", "sources.csv", "SOURCE.md", *(f"images/scene000{i}.jpg" for i in (1, 2, 3))):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    for i in (1, 2):
        name = f"images/scene000{i}.jpg"
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "c" / name).read_bytes()
    generate_scenes(items, SceneOptions(width=320, height=240, n=3, seed=8), tmp_path / "d")
    assert (tmp_path / "a" / "labels.csv").read_bytes() != (tmp_path / "d" / "labels.csv").read_bytes()


def _face_in_scene(src: np.ndarray, item, w: int, h: int) -> np.ndarray:
    """The source image scaled and moved so that its labelled face lands on ``item``'s label."""
    f = item.size / FACE_SIZE
    tx, ty = item.cx - FACE_CX * f, item.cy - FACE_CY * f  # in pixel-edge coordinates
    m = np.float32([[f, 0, tx + 0.5 * f - 0.5], [0, f, ty + 0.5 * f - 0.5]])  # -> pixel centres
    return cv2.warpAffine(src, m, (w, h), flags=cv2.INTER_LINEAR)


def test_the_labelled_place_shows_the_scaled_source_face(faces, tmp_path):
    out = tmp_path / "scenes"
    generate_scenes(load_dataset(faces), OPTS, out)
    src = cv2.imread(str(faces / "images" / "face00.jpg"), cv2.IMREAD_GRAYSCALE)
    for it in load_dataset(out):
        scene = cv2.imread(str(it.path), cv2.IMREAD_GRAYSCALE).astype(np.float32)
        r = it.size * 0.3  # the inner face, where the mask is opaque
        box = np.s_[int(it.cy - r):int(it.cy + r), int(it.cx - r):int(it.cx + r)]

        def match(dx: float, dy: float) -> float:
            moved = LabelledImage(it.path, it.cx + dx, it.cy + dy, it.size, it.width, it.height)
            there = _face_in_scene(src, moved, 320, 240).astype(np.float32)[box]
            return float(np.corrcoef(there.ravel(), scene[box].ravel())[0, 1])

        assert match(0, 0) > 0.95, it.name
        # the label is the best alignment: one pixel off in any direction matches worse
        assert match(0, 0) > max(match(dx, dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))), it.name
        assert match(max(4, it.size / 4), 0) < 0.8, it.name  # and a quarter face off, much worse


@pytest.mark.parametrize("side", [24.0, 61.7, 150.0])
def test_paste_face_labels_the_exact_centre_and_side(tmp_path, side):
    """A bright disc at the source label lands on the returned label (sub-pixel), any scale."""
    yy, xx = np.mgrid[0:101, 0:90]
    cx, cy, size = 40.25, 52.5, 40.0
    src = np.where((xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= 12 ** 2, 255, 0).astype(np.uint8)
    src = cv2.cvtColor(src, cv2.COLOR_GRAY2BGR)
    face = LabelledImage(tmp_path / "x.png", cx, cy, size, 90, 101)
    scene = np.zeros((300, 400, 3), np.uint8)
    sx, sy, s = paste_face(np.random.default_rng(3), scene, src, face, side)
    assert s == pytest.approx(side, rel=0.02)
    g = scene[..., 0].astype(np.float64)
    ys, xs = np.mgrid[0:300, 0:400]
    mx, my = (g * (xs + 0.5)).sum() / g.sum(), (g * (ys + 0.5)).sum() / g.sum()
    assert (mx, my) == pytest.approx((sx, sy), abs=0.15)
    assert s / 2 <= sx <= 400 - s / 2 and s / 2 <= sy <= 300 - s / 2


def test_the_paste_has_no_hard_edge(tmp_path):
    """The mask fades to nothing at the cut's edges: a white patch on black leaves no step."""
    src = np.full((120, 120, 3), 255, np.uint8)
    face = LabelledImage(tmp_path / "x.png", 60, 60, 60, 120, 120)
    scene = np.zeros((400, 400, 3), np.uint8)
    paste_face(np.random.default_rng(0), scene, src, face, 100.0)
    g = scene[..., 0].astype(int)
    assert g.max() == 255
    assert np.abs(np.diff(g, axis=0)).max() < 40 and np.abs(np.diff(g, axis=1)).max() < 40


def test_backgrounds_are_colour_the_right_size_and_seeded():
    a, names = make_background(np.random.default_rng(5), (333, 200))
    b, _ = make_background(np.random.default_rng(5), (333, 200))
    assert a.shape == (200, 333, 3) and a.dtype == np.uint8 and np.array_equal(a, b)
    assert 1 <= len(names) <= 4 and len(set(names)) == len(names)
    assert "astronaut" not in BACKGROUNDS and "camera" not in BACKGROUNDS
    big, _ = make_background(np.random.default_rng(1), (4000, 3000))
    assert big.shape == (3000, 4000, 3) and big.std() > 5


@pytest.mark.parametrize("text", ["1920", "1920x", "axb", "1920x1080x3", "63x100", "100x10", ""])
def test_bad_sizes_are_refused(text):
    with pytest.raises(ValueError, match="--size"):
        parse_size(text)


def test_sizes_and_options_are_checked():
    assert parse_size("640x480") == (640, 480) and parse_size(" 64X64 ") == (64, 64)
    with pytest.raises(ValueError, match="at least 1"):
        SceneOptions(n=0)
    with pytest.raises(ValueError, match="split"):
        SceneOptions(split="validation")
    with pytest.raises(ValueError, match="quality"):
        SceneOptions(quality=0)
    assert SceneOptions(width=64, height=64).face_range == (24.0, 24.0)  # never an empty range


def test_a_non_empty_folder_is_refused_unless_forced(faces, tmp_path):
    out = tmp_path / "busy"
    (out / "images").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    (out / "images" / "scene0099.jpg").write_bytes(b"stale")
    items = load_dataset(faces)
    with pytest.raises(ValueError, match="not empty.*--force"):
        generate_scenes(items, OPTS, out)
    assert not (out / "labels.csv").exists()
    generate_scenes(items, OPTS, out, force=True)
    assert len(load_dataset(out)) == 3
    assert not (out / "images" / "scene0099.jpg").exists() and (out / "notes.txt").read_text() == "mine"
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="not a folder"):
        generate_scenes(items, OPTS, tmp_path / "file", force=True)


def test_missing_face_dataset_is_a_dataset_error(tmp_path):
    with pytest.raises(DatasetError, match="labels.csv is missing"):
        load_dataset(tmp_path / "nowhere")


def test_splits_partition_the_faces_and_scenes_use_only_their_split(faces, tmp_path):
    items = load_dataset(faces)
    test, train = select_faces(items, "test"), select_faces(items, "train")
    assert len(test) == 2 and len(train) == 12
    assert {f.name for f in test} | {f.name for f in train} == {f.name for f in items}
    assert not {f.name for f in test} & {f.name for f in train}
    assert select_faces(items, "all") == items
    assert [f.name for f in test] == [f.name for f, t in zip(items, held_out_mask(N_FAKE)) if t]
    opts = SceneOptions(width=320, height=240, n=5, seed=1, split="test")
    scenes = generate_scenes(items, opts, tmp_path / "t")
    assert {s.source for s in scenes} == {f.name for f in test}  # 5 scenes cycle through both
    assert "`test`" in (tmp_path / "t" / "SOURCE.md").read_text()


def test_the_cli_writes_scenes_and_turns_bad_options_into_exit_2(faces, tmp_path, capsys):
    from service.cli import main

    out = tmp_path / "cli"
    args = ["scenes", "--out", str(out), "--size", "320x240", "--n", "2", "--seed", "3", "--faces", str(faces)]
    assert main(args + ["--quiet"]) == 0
    assert len(load_dataset(out)) == 2 and "digital-eye scenes" in (out / "SOURCE.md").read_text()
    assert main(args + ["--quiet"]) == 2
    assert "digital-eye scenes: error:" in capsys.readouterr().err
    assert main(["scenes", "--out", str(tmp_path / "x"), "--size", "32x32", "--faces", str(faces)]) == 2
    assert main(["scenes", "--out", str(tmp_path / "y"), "--n", "0", "--faces", str(faces)]) == 2
    assert main(["scenes", "--out", str(tmp_path / "z"), "--faces", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "--size" in err and "at least 1" in err and "labels.csv is missing" in err


genki = pytest.mark.skipif(not (GENKI / "labels.csv").is_file(), reason=f"GENKI-SZSL not found at {GENKI}")


@genki
@pytest.mark.genki
def test_test_split_is_the_fold0_models_held_out_list():
    held_file = REPO / "models" / "genki-haar" / "folds" / "fold-0" / "model.json"
    assert held_file.is_file(), f"the committed fold-0 model is missing: {held_file}"
    held = set(json.loads(held_file.read_text())["provenance"]["held_out"])
    items = load_dataset(GENKI)
    assert {f.name for f in select_faces(items, "test")} == held
    assert len(select_faces(items, "train")) == 3000


@genki
@pytest.mark.genki
def test_haar_finds_a_pasted_genki_face(tmp_path):
    """OpenCV's own cascade finds the pasted face at its label (it finds ~84% of them at 640x480)."""
    scenes = generate_scenes(load_dataset(GENKI), SceneOptions(width=640, height=480, n=2, seed=1, split="test"),
                             tmp_path / "g")
    cascade = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_alt2.xml")
    found = []
    for sc in scenes:
        gray = cv2.imread(str(tmp_path / "g" / "images" / sc.file), cv2.IMREAD_GRAYSCALE)
        boxes = cascade.detectMultiScale(gray, 1.1, 3)
        found.append(any(abs(x + w / 2 - sc.cx) < sc.size / 2 and abs(y + h / 2 - sc.cy) < sc.size / 2
                         and 0.5 < w / sc.size < 2 for x, y, w, h in boxes))
    assert any(found), scenes
