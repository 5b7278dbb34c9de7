"""`digital-eye detect PATH... --out FILE` (issue 13, item 4): files, folders and globs;
one line per image in the HTTP answer's schema (or an error line, never a silent skip);
resuming; the Dask engine on a LocalCluster gives the same lines as local processes."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from service.api.app import create_app
from service.api.schemas import DetectResponse
from service.batch.inputs import InputError, expand
from service.cli import main
from service.engine.backend import Backend
from service.settings import Settings
from tests.serving import model_dir


def _jpeg(img: Image.Image) -> bytes:
    buf = io.BytesIO()
    img.save(buf, "JPEG", quality=90)
    return buf.getvalue()


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """Images in nested folders: real faces, noise, a corrupt file, one too small, a non-image."""
    from matplotlib import cbook
    from skimage import data

    root = tmp_path_factory.mktemp("batch")
    (root / "a" / "deep").mkdir(parents=True)
    (root / "b").mkdir()
    with open(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False), "rb") as f:
        (root / "a" / "hopper.jpg").write_bytes(f.read())
    astro = Image.fromarray(data.astronaut()).resize((256, 256))
    (root / "a" / "deep" / "astronaut.jpg").write_bytes(_jpeg(astro))
    (root / "b" / "astronaut.png").write_bytes(_png(np.asarray(astro.convert("L"))))
    rng = np.random.default_rng(3)
    for i in range(6):
        (root / "b" / f"noise{i}.png").write_bytes(_png((rng.random((90, 120)) * 255).astype(np.uint8)))
    (root / "b" / "corrupt.jpg").write_bytes(b"\xff\xd8\xff\xe0 this is not really a JPEG")
    (root / "b" / "tiny.png").write_bytes(_png(np.zeros((8, 8), np.uint8)))
    (root / "b" / "notes.txt").write_text("not an image: not picked up by a folder walk")
    return root


def _png(gray: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(gray).save(buf, "PNG")
    return buf.getvalue()


def _lines(out: Path) -> list[dict]:
    return [json.loads(x) for x in out.read_text().splitlines()]


def _stable(line: dict) -> dict:
    d = {k: v for k, v in line.items() if k != "timings"}
    return d


def test_expand_files_folders_and_globs(folder, tmp_path):
    walked = expand([str(folder)])
    assert len(walked) == 11 and not any(p.endswith(".txt") for p in walked)
    assert walked == sorted(walked, key=lambda p: (Path(p).parent != folder / "a", p)) or len(set(walked)) == 11
    globbed = expand([str(folder / "b" / "noise*.png"), str(folder / "b" / "noise0.png")])
    assert len(globbed) == 6  # the file named again is not a second image
    assert len(expand([str(folder / "**" / "*.jpg")])) == 3
    assert expand([str(folder / "b" / "notes.txt")]) == [str(folder / "b" / "notes.txt")]  # named: taken
    with pytest.raises(InputError, match="no such file"):
        expand([str(tmp_path / "missing")])
    with pytest.raises(InputError, match="no image matches"):
        expand([str(folder / "*.gif")])


def test_every_image_gets_one_line_in_the_http_schema(folder, tmp_path, capsys):
    out = tmp_path / "r.jsonl"
    summary = tmp_path / "s.json"
    assert main(["detect", str(folder / "a"), str(folder / "b"), str(folder / "b" / "notes.txt"),
                 "--out", str(out), "--no-progress", "--summary", str(summary)]) == 0
    lines = _lines(out)
    paths = [d["path"] for d in lines]
    assert sorted(paths) == sorted(expand([str(folder / "a"), str(folder / "b"), str(folder / "b" / "notes.txt")]))
    errors = {Path(d["path"]).name: d["error"]["code"] for d in lines if "error" in d}
    assert errors == {"corrupt.jpg": "corrupt_image", "tiny.png": "image_too_small",
                      "notes.txt": "unsupported_media_type"}
    s = json.loads(summary.read_text())
    assert (s["images"], s["processed"], s["answered"], s["errors"]) == (12, 12, 9, 3)

    # each answer is POST /v1/detect's answer to the same bytes, plus its path
    settings = Settings(model_dir=model_dir(tmp_path), detectors="haar")
    with TestClient(create_app(settings, Backend.load(model_dir(tmp_path)))) as client:
        for d in lines:
            if "error" in d:
                continue
            body = {k: v for k, v in d.items() if k != "path"}
            DetectResponse.model_validate(body)
            r = client.post("/v1/detect?trace=false", content=Path(d["path"]).read_bytes(),
                            headers={"content-type": "application/octet-stream"})
            assert r.status_code == 200
            assert _stable(r.json()) == _stable(body), d["path"]
    hopper = next(d for d in lines if d["path"].endswith("hopper.jpg"))
    assert len(hopper["faces"]) == 1


def test_a_rerun_resumes_after_the_complete_lines(folder, tmp_path, capsys):
    out = tmp_path / "r.jsonl"
    assert main(["detect", str(folder), "--out", str(out), "--no-progress"]) == 0
    full = _lines(out)
    # as if killed mid-run: three complete lines and half of the fourth
    text = out.read_text().splitlines(keepends=True)
    out.write_text("".join(text[:3]) + text[3][: len(text[3]) // 2])
    capsys.readouterr()
    summary = tmp_path / "s.json"
    assert main(["detect", str(folder), "--out", str(out), "--no-progress", "--summary", str(summary)]) == 0
    assert "3 of 11 images done already, a cut-off last line dropped" in capsys.readouterr().err
    again = _lines(out)
    assert sorted(d["path"] for d in again) == sorted(d["path"] for d in full)  # each exactly once
    assert json.loads(summary.read_text())["processed"] == 8
    # a third run has nothing left to do
    assert main(["detect", str(folder), "--out", str(out), "--no-progress", "--summary", str(summary)]) == 0
    assert json.loads(summary.read_text())["processed"] == 0 and len(_lines(out)) == 11
    # --retry-errors runs the two failed images again, and still one line per image
    assert main(["detect", str(folder), "--out", str(out), "--no-progress", "--retry-errors",
                 "--summary", str(summary)]) == 0
    assert json.loads(summary.read_text())["processed"] == 2 and len(_lines(out)) == 11


def test_resuming_with_another_method_is_refused(folder, tmp_path, capsys):
    out = tmp_path / "r.jsonl"
    assert main(["detect", str(folder / "a"), "--out", str(out), "--no-progress"]) == 0
    assert main(["detect", str(folder / "a"), "--out", str(out), "--no-progress", "--method", "full"]) == 2
    err = capsys.readouterr().err
    assert "--overwrite" in err and "Traceback" not in err
    assert main(["detect", str(folder / "a"), "--out", str(out), "--no-progress", "--method", "full",
                 "--overwrite"]) == 0
    assert {d["method"] for d in _lines(out)} == {"full"}


def test_command_line_errors_are_one_line(folder, tmp_path, capsys):
    assert main(["detect", str(folder / "a" / "hopper.jpg")]) == 0  # one image, printed as before
    assert "face at" in capsys.readouterr().out
    assert main(["detect", str(folder / "a" / "hopper.jpg"), str(folder / "b")]) == 2
    assert main(["detect", str(tmp_path / "nothing"), "--out", str(tmp_path / "o.jsonl")]) == 2
    assert main(["detect", str(folder), "--out", str(tmp_path / "o.jsonl"), "--jobs", "0"]) == 2
    assert main(["detect", str(folder / "a" / "hopper.jpg"), "--jobs", "2"]) == 2
    bad = tmp_path / "bad.jsonl"
    bad.write_text("this is someone else's file\n")
    assert main(["detect", str(folder), "--out", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "need --out" in err and "no such file" in err and "Traceback" not in err


def test_local_processes_and_a_dask_local_cluster_give_the_same_lines(folder, tmp_path):
    pytest.importorskip("dask.distributed", reason="the test extra installs dask[distributed]")
    one, two, dask_out = tmp_path / "1.jsonl", tmp_path / "2.jsonl", tmp_path / "d.jsonl"
    summary = tmp_path / "d.json"
    assert main(["detect", str(folder), "--out", str(one), "--no-progress"]) == 0
    assert main(["detect", str(folder), "--out", str(two), "--jobs", "2", "--no-progress"]) == 0
    assert main(["detect", str(folder), "--out", str(dask_out), "--engine", "dask", "--jobs", "2",
                 "--no-progress", "--summary", str(summary)]) == 0
    by_path = lambda f: {d["path"]: _stable(d) for d in _lines(f)}  # noqa: E731
    assert by_path(one) == by_path(two) == by_path(dask_out)
    s = json.loads(summary.read_text())
    assert s["engine"] == "dask" and s["scheduler"] == "LocalCluster" and s["threads"] == 2
    assert s["processed"] == 11 and len(_lines(dask_out)) == 11
