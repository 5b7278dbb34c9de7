"""The calibrate and sweep algorithms (:mod:`service.fit.calibrate`, :mod:`service.fit.sweep`)
and what their commands record, on a tiny synthetic dataset."""

import json
import math

import cv2
import numpy as np
import pytest

from service.cli import main
from service.eye.model import EyeModel
from service.fit.calibrate import (
    MAX_PRIOR,
    evidence_log_odds,
    prior_for_rate,
)
from service.fit.sweep import SweepOptions, stats_cache_path

SIDE = 128


def run(monkeypatch, argv: list[str]) -> int:
    """``digital-eye ARGV`` as typed: the recorded command line comes from ``sys.argv``."""
    monkeypatch.setattr("sys.argv", ["digital-eye", *argv])
    return main(argv)


@pytest.fixture(scope="module")
def noise_dataset(tmp_path_factory):
    """Six 128x128 images of smooth noise, each labelled with a small "face" near a corner (so
    a face-free crop beside it exists)."""
    root = tmp_path_factory.mktemp("noise")
    (root / "images").mkdir()
    rng = np.random.default_rng(0)
    rows = ["file,cx,cy,size,width,height"]
    for i in range(6):
        img = cv2.GaussianBlur(rng.integers(0, 256, (SIDE, SIDE), dtype=np.uint8), (0, 0), 3)
        cv2.imwrite(str(root / "images" / f"n{i}.png"), img)
        rows.append(f"n{i}.png,{20 + 2 * i},{24},{20},{SIDE},{SIDE}")
    (root / "labels.csv").write_text("\n".join(rows) + "\n")
    return root


@pytest.fixture(scope="module")
def fitted(noise_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("model") / "m"
    assert main(["fit", "--data", str(noise_dataset), "--out", str(out), "--jobs", "1", "--folds", "2"]) == 0
    return out


def test_the_evidence_statistic_is_the_log_odds_of_a_face_at_the_neutral_prior():
    assert evidence_log_odds(0.5) == 0.0
    assert evidence_log_odds(0.2) == pytest.approx(math.log(0.8 / 0.2))
    assert math.isfinite(evidence_log_odds(0.0)) and math.isfinite(evidence_log_odds(1.0))


def test_the_prior_puts_the_target_share_of_crops_above_the_threshold():
    evidence = np.linspace(-5.0, 5.0, 101)
    c = prior_for_rate(evidence, 0.1)
    assert c.evidence_threshold == pytest.approx(4.0)
    assert c.no_face_prior == pytest.approx(1 / (1 + math.exp(-4.0)))
    assert (evidence > c.evidence_threshold).mean() <= 0.1
    assert c.false_positive_rate_at_neutral == pytest.approx(50 / 101)
    assert c.n_crops == 101
    # a huge threshold is capped, so something can still be called a face
    assert prior_for_rate(np.array([900.0, 1000.0]), 0.0).no_face_prior == MAX_PRIOR
    record = c.record("digital-eye calibrate")
    assert list(record) == ["command", "n_crops", "target_false_positive_rate", "evidence_threshold",
                            "no_face_prior", "false_positive_rate_at_0.5"]


def test_calibrate_writes_one_prior_into_the_model_and_its_folds(noise_dataset, fitted, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert run(monkeypatch, ["calibrate", "--data", str(noise_dataset), "--model", str(fitted), "--folds", "2",
                 "--skip", "0", "--n", "6", "--target-fpr", "0.5"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["n_crops"] == 6
    folders = [fitted, fitted / "folds" / "fold-0", fitted / "folds" / "fold-1"]
    for folder in folders:
        m = EyeModel.load(folder)
        assert m.no_face_prior == pytest.approx(record["no_face_prior"])
        assert m.provenance["no_face_calibration"] == record
    # the recorded command is relative to where it ran: no absolute path of this machine
    assert str(tmp_path) not in record["command"] and str(noise_dataset) not in record["command"]
    assert record["command"].startswith("digital-eye calibrate --data ../")


def test_evaluate_records_its_paths_relative_to_the_current_folder(noise_dataset, fitted, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(monkeypatch, ["evaluate", "--data", str(noise_dataset), "--model", str(fitted), "--folds", "2",
                 "--json", str(tmp_path / "r" / "eval.json")]) == 0
    res = json.loads((tmp_path / "r" / "eval.json").read_text())
    assert "--json r/eval.json" in res["command"]
    for key in ("command", "dataset", "model"):
        assert str(tmp_path.parent) not in res[key], key


def test_sweep_refits_per_scale_factor_and_caches_its_statistics(noise_dataset, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert run(monkeypatch, ["sweep", "--data", str(noise_dataset), "--scale-factors", "1.5,2.0", "--limit", "6",
                 "--folds", "2", "--jobs", "1", "--stats-dir", "cache", "--json", "sweep.json", "--plots", "fig"]) == 0
    out = json.loads((tmp_path / "sweep.json").read_text())
    assert [p["scale_factor"] for p in out["points"]] == [1.5, 2.0]
    for p in out["points"]:
        assert p["mipomdp"]["n"] == 6 and p["full"]["n"] == 6 and p["speedup"] > 0
    options = SweepOptions(scale_factors=(1.5, 2.0), stats_dir=tmp_path / "cache")
    assert stats_cache_path(options, 1.5).is_file() and stats_cache_path(options, 2.0).is_file()
    assert (tmp_path / "fig" / "fig15_speed_accuracy.png").is_file()
    assert "scaleFactor 1.5: MI-POMDP" in capsys.readouterr().out
    assert str(tmp_path) not in out["command"]


def test_calibrate_probability_cross_fits_each_fold_on_the_other_folds(noise_dataset, fitted, tmp_path, monkeypatch, capsys):
    """``--pairs folds``: fold k's calibration comes from the other fold's held-out searches
    (fold k's own images are never searched for it), the full model's from all of them."""
    from service.eye.results import SearchOptions
    from service.fit.dataset import load_dataset
    from service.fit.probability import fit_isotonic, held_out_pairs

    monkeypatch.chdir(tmp_path)
    folds = [EyeModel.load(fitted / "folds" / f"fold-{k}") for k in (0, 1)]
    p, hits, fold = held_out_pairs(load_dataset(noise_dataset), folds, SearchOptions(), progress=False)
    assert sorted(set(fold)) == [0, 1] and len(p) > 6  # six images and their face-free crops
    assert run(monkeypatch, ["calibrate-probability", "--data", str(noise_dataset), "--model", str(fitted),
                             "--folds", "2", "--pairs", "folds", "--map", "isotonic"]) == 0
    records = json.loads(capsys.readouterr().out)["models"]
    assert [r["model"] for r in records] == ["m", "fold-0", "fold-1"]
    assert EyeModel.load(fitted).calibration == fit_isotonic(p, hits)
    for k in (0, 1):
        m = EyeModel.load(fitted / "folds" / f"fold-{k}")
        assert m.calibration == fit_isotonic(p[fold != k], hits[fold != k])
        assert m.provenance["probability_calibration"]["command"].startswith("digital-eye calibrate-probability --data ../")
        assert m.provenance["probability_calibration"]["n_pairs"] == int((fold != k).sum())
    assert run(monkeypatch, ["calibrate-probability", "--data", str(noise_dataset), "--model", str(fitted),
                             "--folds", "2", "--pairs", "halves"]) == 2  # halves needs the fit's statistics
    assert "--stats" in capsys.readouterr().err


def test_calibrate_probability_fits_the_later_faces_on_two_face_composites(noise_dataset, tmp_path, monkeypatch, capsys):
    """``--later-faces`` (halves): every model gets a second map, fitted on its half models'
    second faces, and says so in its provenance; ``evaluate --two-faces`` measures every face."""
    monkeypatch.chdir(tmp_path)
    assert main(["fit", "--data", str(noise_dataset), "--out", "m", "--jobs", "1", "--folds", "2", "--stats", "s.npz"]) == 0
    before = [EyeModel.load(p) for p in ("m", "m/folds/fold-0", "m/folds/fold-1")]
    capsys.readouterr()
    assert run(monkeypatch, ["calibrate-probability", "--data", str(noise_dataset), "--model", "m", "--folds", "2",
                             "--pairs", "halves", "--map", "isotonic", "--stats", "s.npz", "--per-fold", "6",
                             "--later-faces"]) == 0
    records = json.loads(capsys.readouterr().out)["models"]
    for folder, record, old in zip(("m", "m/folds/fold-0", "m/folds/fold-1"), records, before):
        m = EyeModel.load(folder)
        assert m.calibration is not None and m.version == old.version
        if record["later"] is None:  # no second face found on this noise: no map, and no record of one
            assert m.later_calibration is None and "later_probability_calibration" not in m.provenance
        else:
            assert m.later_calibration.to_dict()["x"] == record["later"]["x"]
            assert m.provenance["later_probability_calibration"]["n_pairs"] == record["later"]["n"]
    assert run(monkeypatch, ["evaluate", "--data", str(noise_dataset), "--model", "m", "--folds", "2",
                             "--two-faces", "2", "--json", "ev.json"]) == 0
    two = json.loads((tmp_path / "ev.json").read_text())["two_faces"]
    assert two["n_composites"] >= 1 and two["max_faces"] == 2 and set(two) >= {"ece", "by_rank", "both_found_rate"}
