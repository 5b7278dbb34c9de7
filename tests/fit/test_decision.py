"""The face/no-face threshold of a calibrated model (:mod:`service.fit.decision`,
``EyeModel.face_decision``) and the ``calibrate-decision`` command."""

import dataclasses
import json

import numpy as np
import pytest

from service.eye.calibration import IsotonicCalibration
from service.eye.model import EyeModel, untrained_model
from service.eye.results import SearchOptions
from service.eye.search import search
from service.fit.decision import CANDIDATES, CropScores, choose_threshold
from tests.eye.conftest import synthetic_tables
from tests.fit.test_calibrate_sweep import fitted, noise_dataset, run  # noqa: F401 (fixtures)
from tests.fakes import Squares
from tests.fit.test_composites import two_squares


def test_the_threshold_is_the_smallest_candidate_under_the_target():
    scores = CropScores(np.array([0.1, 0.3, 0.5, 0.5, 0.6, 0.7, 0.72, 0.9, 0.95, 0.99]), np.array([], bool))
    assert scores.rate_at(0.5) == pytest.approx(0.8)
    assert choose_threshold(scores, target_fpr=0.8).threshold == 0.5
    assert choose_threshold(scores, target_fpr=0.4).threshold == 0.75  # 0.70 still lets 5 of 10 through
    assert choose_threshold(scores, target_fpr=0.0).threshold == CANDIDATES[-1]  # none reaches it: the largest
    d = choose_threshold(scores, target_fpr=0.4)
    assert d.rates["0.75"] == pytest.approx(0.3) and d.n_crops == 10


def test_the_target_can_be_the_full_scans_rate_plus_a_margin():
    scores = CropScores(np.array([0.2, 0.55, 0.6, 0.8]), np.array([True, False, False, False]))
    d = choose_threshold(scores, within_full=0.25)  # full: 0.25, so at most 0.5 of the crops
    assert d.full_false_positive_rate == 0.25 and d.target_false_positive_rate == pytest.approx(0.5)
    assert d.threshold == 0.6
    with pytest.raises(ValueError, match="exactly one"):
        choose_threshold(scores)
    with pytest.raises(ValueError, match="full scan"):
        choose_threshold(CropScores(np.array([0.6]), np.array([], bool)), within_full=0.03)


def test_the_search_reports_a_face_only_at_the_models_threshold(tmp_path):
    model = untrained_model(synthetic_tables())
    sure = dataclasses.replace(model, calibration=IsotonicCalibration((0.0, 1.0), (0.7, 0.7)),
                               later_calibration=IsotonicCalibration((0.0, 1.0), (0.7, 0.7)))
    two = SearchOptions(max_faces=2, trace=False)
    assert len(search(two_squares(), sure, Squares(), two).faces) == 2
    strict = dataclasses.replace(sure, face_decision=0.75)
    res = search(two_squares(), strict, Squares(), two)
    assert res.faces == () and res.map_cell == search(two_squares(), sure, Squares(), two).map_cell
    # stored, read back and part of the answers' version; the default is not written
    assert strict.answers_version != sure.answers_version and strict.version == sure.version
    strict.save(tmp_path / "strict")
    sure.save(tmp_path / "sure")
    assert json.loads((tmp_path / "strict" / "model.json").read_text())["face_decision"] == 0.75
    assert "face_decision" not in json.loads((tmp_path / "sure" / "model.json").read_text())
    assert EyeModel.load(tmp_path / "strict").face_decision == 0.75
    assert EyeModel.load(tmp_path / "sure").face_decision == 0.5
    with pytest.raises(ValueError, match="face_decision"):
        dataclasses.replace(sure, face_decision=1.5)


def test_calibrate_decision_needs_a_calibration_then_writes_the_model_and_its_folds(
        noise_dataset, fitted, tmp_path, monkeypatch, capsys):  # noqa: F811
    import shutil

    model = tmp_path / "m"
    shutil.copytree(fitted, model)
    argv = ["calibrate-decision", "--data", str(noise_dataset), "--model", str(model), "--folds", "2",
            "--skip", "0", "--n", "6", "--within-full", "0.0"]
    assert run(monkeypatch, argv) != 0  # a clear message, not a traceback
    assert "run calibrate-probability first" in capsys.readouterr().err
    folders = [model, model / "folds" / "fold-0", model / "folds" / "fold-1"]
    for folder in folders:  # every crop's top place comes out at 0.6 after this map
        m = EyeModel.load(folder)
        dataclasses.replace(m, calibration=IsotonicCalibration((0.0, 1.0), (0.6, 0.6))).save(folder)
    prior = ["calibrate", "--data", str(noise_dataset), "--model", str(model), "--folds", "2", "--skip", "0", "--n", "6"]
    assert run(monkeypatch, prior) != 0  # calibrated: the prior is not the knob any more
    assert "calibrate-decision" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    assert run(monkeypatch, argv) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["n_crops"] == 6
    assert record["false_positive_rate_by_threshold"]["0.60"] == 1.0
    assert record["false_positive_rate_by_threshold"]["0.65"] == 0.0
    expected = 0.65 if record["full_false_positive_rate"] < 1.0 else 0.5
    assert record["face_decision"] == expected
    for folder in folders:
        m = EyeModel.load(folder)
        assert m.face_decision == expected and m.provenance["face_decision"] == record
    assert str(tmp_path) not in record["command"]
