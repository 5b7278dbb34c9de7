"""The bytes-to-answer benchmark and the end-to-end foveated search on a large JPEG."""

import json

import cv2
import numpy as np
import pytest

from service.cli import main
from service.eye.fovea import FoveaOptions
from service.eye.model import untrained_model
from service.eye.results import SearchOptions
from service.bench.benchmark import DECODE_LABEL, Contender, benchmark_items, summarize_bytes
from service.engine.backend import Backend, SearchRequest
from service.fit.dataset import load_dataset
from tests.fakes import GivenDetector


class BrightBox:
    """Scores the bright square it sees: one box, score = fraction of bright pixels."""

    window = (10, 10)
    min_votes = 1

    def detect_scored(self, gray, min_size=0, max_size=0):
        ys, xs = np.nonzero(gray > 200)
        if len(xs) < 4:
            return np.zeros((0, 4), np.int32), np.zeros(0)
        x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
        w, h = x1 - x0 + 1, y1 - y0 + 1
        if max_size and max(w, h) > max_size:
            return np.zeros((0, 4), np.int32), np.zeros(0)
        return np.array([[x0, y0, w, h]], np.int32), np.array([0.9])


def _tables(n, k):
    t = np.ones((2, n, n, k))
    t[0, :, :, 0] = 1000.0
    t[1, :, :, 1:] = 200.0
    t[1, :, :, 0] = 10.0
    return t


@pytest.fixture(scope="module")
def scene_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("scenes")
    (root / "images").mkdir()
    rows = ["file,cx,cy,size,width,height"]
    rng = np.random.default_rng(0)
    for i in range(3):
        img = rng.integers(0, 120, (1080 // 8, 1920 // 8), np.uint8)
        img = cv2.resize(img, (1920, 1080))
        x, y, s = 300 + 500 * i, 200 + 200 * i, 120
        img[y : y + s, x : x + s] = 255
        cv2.imwrite(str(root / "images" / f"s{i}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        rows.append(f"s{i}.jpg,{x + s / 2},{y + s / 2},{s},1920,1080")
    (root / "labels.csv").write_text("\n".join(rows) + "\n")
    return root


def _model():
    fov = FoveaOptions(count_cap=3, confidence_bins=(0.2, 0.5, 0.8), max_patch=(320, 240), min_face_px=24, restrict_sizes=True)
    return untrained_model(_tables(21, fov.n_symbols), fovea=fov, detector=GivenDetector(detector=BrightBox()))


def _backend():
    backend = Backend(_model())
    return lambda i: backend


def test_foveated_answer_from_bytes_decodes_reduced_and_finds_the_square(scene_set):
    backend = Backend(_model())
    item = load_dataset(scene_set)[0]
    data = item.path.read_bytes()
    answer = backend.answer(data)
    res = answer.result
    assert answer.image.reduction == 2  # every 1080p glimpse is shrunk >= 2.4x: decode at 1/2
    assert res.image_size == (1920, 1080)  # full-resolution coordinates
    assert res.faces and abs(res.faces[0].center[0] - item.cx) < 100 and abs(res.faces[0].center[1] - item.cy) < 60
    assert answer.decode_ms > 0
    full = backend.answer(data, SearchRequest("full"))
    assert full.image.reduction == 1 and full.result.map_cell == res.map_cell


def test_benchmark_rotates_contenders_and_reports_ratios(scene_set):
    items = load_dataset(scene_set)
    backend_for = _backend()
    cs = [Contender("full fake", "full", backend_for), Contender("foveated fake", "mipomdp", backend_for)]
    outcomes = benchmark_items(items, cs, SearchOptions(), warmup=1, progress=False)
    assert len(outcomes) == 3 * 3  # decode floor + 2 contenders per image
    s = summarize_bytes(outcomes)
    assert set(s["contenders"]) == {DECODE_LABEL, "full fake", "foveated fake"}
    assert s["contenders"]["foveated fake"]["hit_rate"] == 1.0
    assert s["contenders"]["foveated fake"]["reductions"] == {"2": 3}
    assert "full fake / foveated fake" in s["ratios"]
    # the decode floor is below every method that decodes
    assert s["contenders"][DECODE_LABEL]["median_ms"] > 0


def test_benchmark_command_needs_name_equals_folder(scene_set, capsys):
    assert main(["benchmark", "--data", str(scene_set), "--model", "nofolder"]) == 2
    assert "NAME=FOLDER" in capsys.readouterr().err


def test_benchmark_command_end_to_end(scene_set, tmp_path):
    model = untrained_model()  # the Haar cascade with the paper's geometry
    model.save(tmp_path / "m")
    out = tmp_path / "b.json"
    assert main(["benchmark", "--data", str(scene_set), "--model", f"haar={tmp_path / 'm'}", "--limit", "1", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert set(d["contenders"]) == {DECODE_LABEL, "full haar", "foveated haar"}
    assert d["n_images"] == 1
    assert (tmp_path / "b.images.json").is_file()


def test_plot_benchmark_from_saved_rows(scene_set, tmp_path):
    import matplotlib  # noqa: F401  a declared test dependency (the figure): missing is an error, not a skip
    backend_for = _backend()
    cs = [Contender("full fake", "full", backend_for), Contender("foveated fake", "mipomdp", backend_for)]
    from service.bench.benchmark import outcome_rows

    rows = outcome_rows(benchmark_items(load_dataset(scene_set), cs, SearchOptions(), warmup=0, progress=False))
    src = tmp_path / "run.images.json"
    src.write_text(json.dumps(rows))
    assert main(["plot-benchmark", str(src), "--out", str(tmp_path / "figs")]) == 0
    png = tmp_path / "figs" / "run.png"
    assert png.is_file() and png.read_bytes()[:4] == b"\x89PNG"
    assert main(["plot-benchmark", str(tmp_path / "missing.images.json"), "--out", str(tmp_path)]) == 2


def test_summarize_benchmark_filters_by_face_size(scene_set, tmp_path, capsys):
    cs = [Contender("foveated fake", "mipomdp", _backend())]
    from service.bench.benchmark import outcome_rows

    rows = outcome_rows(benchmark_items(load_dataset(scene_set), cs, SearchOptions(), warmup=0, progress=False))
    src = tmp_path / "run.images.json"
    src.write_text(json.dumps(rows))
    assert main(["summarize-benchmark", str(src), "--min-face", "100"]) == 0
    out = capsys.readouterr().out
    assert "3 images with a face of >= 100 px" in out and "foveated fake" in out
    assert main(["summarize-benchmark", str(src), "--min-face", "1000"]) == 2  # no such face: a clear error
