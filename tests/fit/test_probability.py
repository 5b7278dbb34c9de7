"""The probability calibration: Platt scaling fitted by maximum likelihood, stored in the
model, applied by the search."""

import dataclasses

import numpy as np

from service.eye.calibration import ProbabilityCalibration, log_odds
from service.eye.model import EyeModel, untrained_model
from service.eye.results import SearchOptions
from service.eye.search import search
from service.fit.probability import fit_platt
from tests.eye.conftest import FaceAt, synthetic_tables


def test_platt_recovers_the_slope_and_intercept_it_was_drawn_from():
    rng = np.random.default_rng(0)
    p = rng.uniform(0.01, 0.99, 20000)
    truth = ProbabilityCalibration(0.5, 1.0)
    hits = rng.random(p.size) < np.array([truth(x) for x in p])
    cal = fit_platt(p, hits)
    assert abs(cal.a - 0.5) < 0.05 and abs(cal.b - 1.0) < 0.08 and cal.n == p.size
    assert np.isfinite(log_odds(np.array([0.0, 1.0]))).all()


def test_a_calibrated_model_saves_loads_and_decides_by_its_calibration(tmp_path):
    img = np.zeros((210, 210), np.uint8)
    img[152:172, 42:62] = 255
    model = untrained_model(synthetic_tables())
    found = search(img, model, FaceAt(), SearchOptions())
    assert found.faces
    never = dataclasses.replace(model, calibration=ProbabilityCalibration(1.0, -50.0))
    never.save(tmp_path / "m")
    back = EyeModel.load(tmp_path / "m")
    assert back.calibration == ProbabilityCalibration(1.0, -50.0)
    assert search(img, back, FaceAt(), SearchOptions()).faces == ()  # calibrated p << 0.5: no face
    always = dataclasses.replace(model, calibration=ProbabilityCalibration(0.0, 3.0))
    (face,) = search(img, always, FaceAt(), SearchOptions()).faces
    assert abs(face.probability - 1 / (1 + np.exp(-3.0))) < 1e-9  # the reported probability is calibrated
