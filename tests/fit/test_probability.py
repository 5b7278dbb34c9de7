"""The probability calibration: Platt scaling fitted by maximum likelihood and isotonic
regression, stored in the model, applied by the search to the mass at a face's place."""

import dataclasses

import numpy as np
import pytest

from service.eye.belief import Belief
from service.eye.calibration import (
    PLACE_RADIUS,
    IsotonicCalibration,
    ProbabilityCalibration,
    calibration_from_dict,
    log_odds,
)
from service.eye.model import EyeModel, untrained_model
from service.eye.results import SearchOptions
from service.eye.search import search
from service.fit.probability import fit_isotonic, fit_platt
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


def test_isotonic_regression_is_monotone_and_finds_the_rate_of_each_step():
    rng = np.random.default_rng(1)
    p = rng.uniform(0.0, 1.0, 20000)
    hits = rng.random(p.size) < np.where(p < 0.5, 0.2, 0.8)
    cal = fit_isotonic(p, hits)
    ys = [cal(x) for x in np.linspace(0.0, 1.0, 101)]
    assert all(b >= a for a, b in zip(ys, ys[1:])) and cal.n == p.size
    assert abs(cal(0.25) - 0.2) < 0.05 and abs(cal(0.75) - 0.8) < 0.05
    assert cal(-1.0) == cal(0.0) and cal(2.0) == cal(1.0)  # flat beyond the knots


def test_an_isotonic_calibration_is_stored_read_back_and_decides(tmp_path):
    img = np.zeros((210, 210), np.uint8)
    img[152:172, 42:62] = 255
    model = untrained_model(synthetic_tables())
    low = dataclasses.replace(model, calibration=IsotonicCalibration((0.0, 1.0), (0.1, 0.3), 7))
    low.save(tmp_path / "m")
    back = EyeModel.load(tmp_path / "m")
    assert back.calibration == IsotonicCalibration((0.0, 1.0), (0.1, 0.3), 7)
    assert search(img, back, FaceAt(), SearchOptions()).faces == ()  # at most 0.3: no face
    high = dataclasses.replace(model, calibration=IsotonicCalibration((0.0, 1.0), (0.6, 0.6)))
    (face,) = search(img, high, FaceAt(), SearchOptions()).faces
    assert face.probability == pytest.approx(0.6)
    with pytest.raises(ValueError, match="unknown probability calibration"):
        calibration_from_dict({"kind": "beta"})
    assert calibration_from_dict({"a": 1.0, "b": 0.0}) == ProbabilityCalibration(1.0, 0.0)  # the first stored form


def test_the_raw_probability_is_the_belief_mass_at_the_face_s_place():
    """Uncalibrated, a face reports the belief's mass within 1.5 cells of its cell (the
    event a hit is scored by), not the posterior of the one cell."""
    img = np.zeros((210, 210), np.uint8)
    img[152:172, 42:62] = 255
    model = untrained_model(synthetic_tables())
    belief = Belief(model.grid_size, model.no_face_prior)
    res = search(img, model, FaceAt(), SearchOptions(), initial_belief=belief)
    (face,) = res.faces
    assert face.probability == pytest.approx(belief.mass_near(face.cell, PLACE_RADIUS))
    assert face.probability == pytest.approx(res.place_probability)
    assert res.place_probability >= res.map_probability
    col, row = face.cell
    post = belief.face_probabilities()
    assert belief.mass_near(face.cell, PLACE_RADIUS) == pytest.approx(post[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2].sum())
