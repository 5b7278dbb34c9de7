import numpy as np
import pytest

from service.eye.belief import Belief


def test_update_against_hand_computed_case():
    # 2x2 grid, no "no face": prior 1/4 each; likelihood ratios 1, 2, 3, 4
    b = Belief(2, no_face_prior=0.0)
    b.update(np.log(np.array([[1.0, 2.0], [3.0, 4.0]])))
    assert np.allclose(b.face_probabilities(), np.array([[1, 2], [3, 4]]) / 10)
    # a second observation multiplies in (static target, eq. 12)
    b.update(np.log(np.array([[4.0, 1.0], [1.0, 1.0]])))
    assert np.allclose(b.face_probabilities(), np.array([[4, 2], [3, 4]]) / 13)
    assert b.map_cell() == (0, 0)
    p = np.array([4, 2, 3, 4]) / 13
    assert b.entropy() == pytest.approx(-(p * np.log(p)).sum())


def test_no_face_hypothesis():
    b = Belief(3, no_face_prior=0.5)
    assert b.no_face_probability == pytest.approx(0.5)
    assert b.face_probabilities().sum() == pytest.approx(0.5)
    # evidence against a face everywhere -> "no face" wins
    b.update(np.full((3, 3), -2.0))
    assert b.no_face_probability > 0.85
    # strong evidence for one cell -> the face wins
    e = np.zeros((3, 3))
    e[2, 1] = 10.0
    b.update(e)
    assert b.no_face_probability < 0.01
    assert b.map_cell() == (1, 2)
    assert b.probabilities().sum() == pytest.approx(1)
    assert b.face_distribution().sum() == pytest.approx(1)


def test_suppress_found_face_leaves_the_rest():
    b = Belief(3, no_face_prior=0.5)
    e = np.zeros((3, 3))
    e[0, 0], e[2, 2] = 10.0, 8.0
    b.update(e)
    assert b.map_cell() == (0, 0)
    mask = np.zeros((3, 3), bool)
    mask[0, 0] = True
    b.suppress(mask)
    assert b.face_probabilities()[0, 0] == 0
    assert b.map_cell() == (2, 2)
    assert b.no_face_probability < 0.01


def test_extreme_evidence_stays_finite():
    b = Belief(4, no_face_prior=0.1)
    b.update(np.full((4, 4), -1e4))
    assert np.isfinite(b.probabilities()).all()
    assert b.no_face_probability == pytest.approx(1)
    b2 = Belief(4, 0.0)
    b2.update(np.full((4, 4), 1e5))
    assert np.allclose(b2.face_probabilities(), 1 / 16)


def test_prior_validation():
    with pytest.raises(ValueError):
        Belief(3, 1.0)
