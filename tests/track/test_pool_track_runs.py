import json

import pytest

from tests.scripts import load_script


def summary(frames, mean_ms, faces, hit_rate, cuts=0, within=0.0, free=0, fpr=0.0):
    return {"frames": frames, "mean_ms": mean_ms, "visible_faces": faces, "hit_rate": hit_rate, "cuts": cuts,
            "reacquired_within_3": within, "face_free_frames": free, "false_positive_rate": fpr}


def test_two_sets_are_pooled_by_their_own_denominators(tmp_path):
    a = {"variants": {"v": summary(60, 10.0, 50, 0.9, 2, 1.0, 10, 0.1)},
         "eye": summary(60, 40.0, 50, 0.8), "full": summary(60, 200.0, 50, 1.0)}
    b = {"variants": {"v": summary(40, 20.0, 30, 0.5, 2, 0.5, 0, 0.0)},
         "eye": summary(40, 40.0, 30, 0.9), "full": summary(40, 100.0, 30, 1.0)}
    paths = []
    for i, run in enumerate((a, b)):
        paths.append(tmp_path / f"run{i}.json")
        paths[-1].write_text(json.dumps(run))
    out = tmp_path / "pooled.json"
    assert load_script("pool_track_runs").main(["--runs", *map(str, paths), "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["methods"]
    v = rows["v"]
    assert v["hits"] == 45 + 15 and v["hit_rate"] == pytest.approx(60 / 80, abs=1e-4)
    assert v["mean_ms"] == pytest.approx((600 + 800) / 100)
    assert (v["reacquired_within_3"], v["cuts"], v["false_positives"], v["face_free_frames"]) == (3, 4, 1, 10)
    assert v["x_eye"] == pytest.approx(14.0 / 40.0, abs=1e-4)
    assert rows["full"]["mean_ms"] == pytest.approx(160.0) and v["x_full"] == pytest.approx(14.0 / 160.0, abs=1e-4)


def test_a_file_that_is_no_run_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert load_script("pool_track_runs").main(["--runs", str(bad), "--json", str(tmp_path / "o.json")]) == 2
    assert "not a compare-looks or evaluate-track JSON" in capsys.readouterr().err
