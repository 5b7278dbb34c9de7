import json

import pytest

from tests.scripts import load_script


def rec(clip, index, ms, error, mode, cut=False):
    return {"clip": clip, "index": index, "ms": ms, "error": error, "mode": mode, "cut": cut}


def test_frames_are_grouped_by_mode_scene_and_face(tmp_path):
    frames = {"track": [rec("c", 0, 40.0, 0.0, "acquire"), rec("c", 1, 5.0, 0.5, "track"), rec("c", 2, 5.0, 3.0, "track"),
                        rec("c", 3, 50.0, None, "acquire", cut=True)],
              "eye": [rec("c", i, 40.0, 0.0, "eye") for i in range(4)]}
    path = tmp_path / "f.json"
    path.write_text(json.dumps({"frames": frames}))
    out = tmp_path / "shares.json"
    assert load_script("track_time_shares").main(["--frames", str(path), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["frames"] == 4 and result["track_over_eye"] == pytest.approx(100 / 160)
    groups = {(g["mode"], g["scene"], g["face"]): g for g in result["groups"]}
    assert set(groups) == {("acquire", "new", "face"), ("track", "continued", "face"), ("acquire", "new", "no face")}
    tracked = groups[("track", "continued", "face")]
    assert (tracked["frames"], tracked["hits"], tracked["faces"], tracked["track_ms"]) == (2, 1, 2, 5.0)
    assert tracked["share_of_track_time"] == pytest.approx(0.1)


def test_runs_of_other_frames_are_refused(tmp_path, capsys):
    frames = {"track": [rec("c", 0, 1.0, None, "track")], "eye": [rec("c", 1, 1.0, None, "eye")]}
    path = tmp_path / "f.json"
    path.write_text(json.dumps({"frames": frames}))
    assert load_script("track_time_shares").main(["--frames", str(path), "--json", str(tmp_path / "o.json")]) == 2
    assert "not the same frames" in capsys.readouterr().err
