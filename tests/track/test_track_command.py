import json

import cv2
import numpy as np
import pytest

from service.cli import main


@pytest.fixture
def astronaut_frames(tmp_path):
    """Six 320x240 frames of the astronaut photo (a real face) panning slowly."""
    from skimage import data

    gray = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY)
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(6):
        x = 100 + 4 * i
        cv2.imwrite(str(folder / f"f{i:03d}.png"), gray[0:240, x:x + 320])
    return folder


@pytest.mark.parametrize("method", ["track", "eye", "full"])
def test_track_command_writes_the_issue_schema(tmp_path, astronaut_frames, method):
    out = tmp_path / "out.json"
    assert main(["track", str(astronaut_frames), "--json", str(out), "--method", method, "--detector", "haar"]) == 0
    d = json.loads(out.read_text())
    assert d["n_frames"] == 6 and d["method"] == method
    assert d["mean_ms"] > 0 and d["median_ms"] > 0
    assert [f["index"] for f in d["frames"]] == list(range(6))
    found = [f for f in d["frames"] if f["faces"]]
    assert len(found) >= 5
    for i, fr in enumerate(d["frames"]):
        for face in fr["faces"]:
            assert set(face) == {"box", "center", "probability", "track_id"}
            # the astronaut's face is near x = 235 - 4 i, y = 110 in these crops
            assert abs(face["center"][0] - (235 - 100 - 4 * i)) < 40 and abs(face["center"][1] - 110) < 40
    assert len({f["faces"][0]["track_id"] for f in found}) == 1


def test_track_command_refuses_bad_input(tmp_path, capsys):
    assert main(["track", str(tmp_path / "missing"), "--json", str(tmp_path / "o.json")]) == 2
    assert "no such video" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["track", str(tmp_path / "empty"), "--json", str(tmp_path / "o.json")]) == 2
    assert main(["evaluate-track", "--data", str(tmp_path / "empty"), "--json", str(tmp_path / "o.json")]) == 2
    assert "not a clip set" in capsys.readouterr().err


def test_track_looks_every_nth_frame_when_asked_and_refuses_what_it_cannot_use(tmp_path, astronaut_frames, capsys):
    out = tmp_path / "out.json"
    assert main(["track", str(astronaut_frames), "--json", str(out), "--detector", "haar", "--look-every", "2"]) == 0
    d = json.loads(out.read_text())
    assert sum(bool(f["faces"]) for f in d["frames"]) >= 5
    assert main(["track", str(astronaut_frames), "--json", str(out), "--look-every", "0"]) == 2
    assert "look_every must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # compare-looks sets the tracker per variant: its options are not taken
        main(["compare-looks", "--data", str(tmp_path), "--json", str(out), "--acquire-fallback", "full"])
    assert "unrecognized arguments" in capsys.readouterr().err


def test_plot_track_redraws_the_figure(tmp_path):
    rec = lambda i, ms, mode: {"clip": "clip0001", "index": i, "ms": ms, "error": 0.5, "mode": mode, "cut": i == 2}
    frames = {"track": [rec(i, 10.0, "track") for i in range(4)], "full": [rec(i, 90.0, "full") for i in range(4)]}
    src = tmp_path / "frames.json"
    src.write_text(json.dumps({"command": "x", "frames": frames}))
    out = tmp_path / "fig.png"
    assert main(["plot-track", str(src), "--out", str(out), "--title", "cnn"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    src.write_text("{}")
    assert main(["plot-track", str(src), "--out", str(out)]) == 2


def test_score_track_refuses_a_missing_answers_folder(tmp_path, capsys):
    (tmp_path / "clips.json").write_text("{}")
    code = main(["score-track", "--data", str(tmp_path), "--answers", str(tmp_path / "nope"), "--json", str(tmp_path / "o.json")])
    assert code == 2 and "no answers folder" in capsys.readouterr().err
