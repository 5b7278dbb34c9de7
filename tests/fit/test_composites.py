"""Every reported face's probability: two-face composites, the later faces' calibration
(``EyeModel.later_calibration``) and how the search applies it."""

import dataclasses
import json

import cv2
import numpy as np
import pytest

from service.eye.calibration import IsotonicCalibration
from service.eye.grid import Rect
from service.eye.model import EyeModel, untrained_model
from service.eye.results import Face, SearchOptions, SearchResult
from service.eye.search import search
from service.fit.composites import face_hits, same_fold_pairs, side_by_side
from service.fit.dataset import LabelledImage
from tests.eye.conftest import synthetic_tables
from tests.fakes import Squares


def two_squares():
    img = np.zeros((210, 210), np.uint8)
    img[152:172, 42:62] = 255  # cell (5, 16)
    img[30:50, 150:170] = 255  # cell (15, 3)
    return img


def test_side_by_side_puts_both_faces_at_the_smaller_height(tmp_path):
    a, b = np.full((100, 80), 50, np.uint8), np.full((200, 120), 200, np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), a)
    cv2.imwrite(str(tmp_path / "b.png"), b)
    ia = LabelledImage(tmp_path / "a.png", 40.0, 50.0, 30.0, 80, 100)
    ib = LabelledImage(tmp_path / "b.png", 60.0, 100.0, 60.0, 120, 200)
    frame = side_by_side(ia, ib)
    assert frame.gray.shape == (100, 80 + 60)
    assert frame.centers == ((40.0, 50.0), (80 + 30.0, 50.0))
    assert frame.gray[50, 10] == 50 and frame.gray[50, 100] == 200


def test_each_labelled_face_makes_one_hit_most_probable_first():
    faces = (Face(Rect(0, 0, 10, 10), (5.0, 5.0), (1, 1), 0.6, round=2),
             Face(Rect(0, 0, 10, 10), (5.0, 5.0), (1, 2), 0.9, round=1))
    res = SearchResult("mipomdp", (210, 210), faces, (1, 2), 0.9, 0.0, 0.0, 1)
    by_p = face_hits(res, ((15.0, 15.0),), 21)
    assert [(f.probability, hit) for f, hit in by_p] == [(0.9, True), (0.6, False)]  # one face, claimed once
    by_round = face_hits(res, ((15.0, 15.0),), 21, order="round")
    assert [f.round for f, _ in by_round] == [1, 2]


def test_same_fold_pairs_never_mix_folds():
    folds = [0, 1, 0, 1, 1, 0, 2]
    assert same_fold_pairs(len(folds), folds.__getitem__, 10) == [(0, 2), (1, 3)]
    assert same_fold_pairs(len(folds), folds.__getitem__, 1) == [(0, 2)]


def test_later_faces_use_their_own_calibration():
    model = untrained_model(synthetic_tables())
    two = SearchOptions(max_faces=2, trace=False)
    plain = search(two_squares(), model, Squares(), two)
    assert [f.round for f in sorted(plain.faces, key=lambda f: f.round)] == [1, 2]
    assert all(f.raw_probability == f.probability for f in plain.faces)  # no calibration: raw
    never = dataclasses.replace(model, later_calibration=IsotonicCalibration((0.0, 1.0), (0.0, 0.0)))
    alone = search(two_squares(), never, Squares(), two)
    assert len(alone.faces) == 1 and alone.faces[0].round == 1  # the first face keeps its (absent) calibration
    sure = dataclasses.replace(model, later_calibration=IsotonicCalibration((0.0, 1.0), (0.7, 0.7)))
    both = search(two_squares(), sure, Squares(), two)
    later = next(f for f in both.faces if f.round == 2)
    assert later.probability == 0.7 and 0 < later.raw_probability <= 1


def test_the_later_calibration_is_stored_versioned_and_read_back(tmp_path):
    m = untrained_model(synthetic_tables())
    later = dataclasses.replace(m, later_calibration=IsotonicCalibration((0.2, 0.9), (0.1, 0.8), 12))
    assert later.answers_version != m.answers_version and later.version == m.version
    later.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    assert meta["later_probability_calibration"]["kind"] == "isotonic"
    assert EyeModel.load(tmp_path / "m").later_calibration == later.later_calibration
    m.save(tmp_path / "plain")
    assert EyeModel.load(tmp_path / "plain").later_calibration is None


def test_the_later_faces_calibration_needs_the_halves(tmp_path):
    from service.fit.probability import calibrate_probabilities

    with pytest.raises(ValueError, match="--pairs halves"):
        calibrate_probabilities([], tmp_path, 0, SearchOptions(), pairs="folds", later_faces=True)
