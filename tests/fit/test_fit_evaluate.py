"""fit -> evaluate end to end on a tiny dataset made from a test-dependency photo."""

import json

import numpy as np
import pytest

from service.cli import main
from service.eye.model import EyeModel
from service.fit.dataset import DatasetError, fold_assignment, load_dataset


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    from skimage import data as skdata  # a declared test dependency: provides the astronaut photo
    import cv2

    root = tmp_path_factory.mktemp("tiny")
    (root / "images").mkdir()
    img = cv2.cvtColor(skdata.astronaut(), cv2.COLOR_RGB2GRAY)
    rows = ["file,cx,cy,size,width,height"]
    side = 128
    small = cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)
    s = side / 512
    cx, cy, size = 205 * s, 105 * s, 90 * s  # the astronaut's face
    variants = {
        "a.png": (small, cx),
        "b.png": (np.ascontiguousarray(small[:, ::-1]), side - cx),
        "c.png": (np.clip(small.astype(int) + 20, 0, 255).astype(np.uint8), cx),
        "d.png": (np.ascontiguousarray(small[:, ::-1]) // 2 + 60, side - cx),
    }
    for name, (im, x) in variants.items():
        cv2.imwrite(str(root / "images" / name), im)
        rows.append(f"{name},{x:.1f},{cy:.1f},{size:.1f},{side},{side}")
    (root / "labels.csv").write_text("\n".join(rows) + "\n")
    return root


def test_fit_then_evaluate_with_folds(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "m"
    stats = tmp_path / "stats.npz"
    assert main(["fit", "--data", str(tiny_dataset), "--out", str(out), "--jobs", "1", "--folds", "2", "--stats", str(stats)]) == 0
    m = EyeModel.load(out)
    assert m.provenance["n_images"] == 4 and m.provenance["split"] == "all"
    # each (image, fixation, cell) adds exactly one count
    assert m.observation.tables.sum() - m.observation.tables.size == 4 * 441 * 441
    held = [EyeModel.load(out / "folds" / f"fold-{f}").provenance["held_out"] for f in range(2)]
    assert sorted(held[0] + held[1]) == ["a.png", "b.png", "c.png", "d.png"]
    assert not set(held[0]) & set(held[1])
    # refitting from the cache computes no image again and gives the same tables
    assert main(["fit", "--data", str(tiny_dataset), "--out", str(tmp_path / "m2"), "--jobs", "1", "--folds", "0", "--stats", str(stats)]) == 0
    m2 = EyeModel.load(tmp_path / "m2")
    assert m2.provenance["images_computed_in_this_run"] == 0
    assert np.array_equal(m2.observation.tables, m.observation.tables)

    js = tmp_path / "eval.json"
    assert main(["evaluate", "--data", str(tiny_dataset), "--model", str(out), "--folds", "2", "--json", str(js), "--face-free", "2"]) == 0
    res = json.loads(js.read_text())
    assert res["n_images"] == 4
    for method in ("mipomdp", "full"):
        r = res["methods"][method]
        for key in ("mean_ms", "median_ms", "ms_per_kpx", "mean_grid_error", "hit_rate", "mean_fixations"):
            assert key in r
        assert r["n"] == 4
    assert res["speedup"] == pytest.approx(res["methods"]["full"]["mean_ms"] / res["methods"]["mipomdp"]["mean_ms"])
    assert res["methods"]["mipomdp"]["mean_fixations"] >= 1
    assert "Error (grid cells)" in capsys.readouterr().out


def test_fold_assignment_is_balanced_and_seeded():
    a = fold_assignment(3500, 7, seed=0)
    assert np.bincount(a).tolist() == [500] * 7
    assert np.array_equal(a, fold_assignment(3500, 7, seed=0))
    assert not np.array_equal(a, fold_assignment(3500, 7, seed=1))


def test_bad_dataset_folder_is_a_clear_cli_error(tmp_path, capsys):
    assert main(["fit", "--data", str(tmp_path), "--out", str(tmp_path / "x")]) == 2
    assert "labels.csv" in capsys.readouterr().err
    with pytest.raises(DatasetError):
        load_dataset(tmp_path)


def test_detect_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["detect", str(tmp_path / "missing.jpg")]) == 2
    (tmp_path / "t.jpg").write_text("not an image")
    assert main(["detect", str(tmp_path / "t.jpg")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "not an image" in err
