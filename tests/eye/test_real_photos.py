"""The shipped model on real photos that it was not fitted on (test dependencies)."""

import numpy as np
import pytest

from service.eye.model import EyeModel, default_model_dir
from service.eye.results import SearchOptions
from service.eye.search import search
from service.eye.baseline import full_scan


@pytest.fixture(scope="module")
def model():
    return EyeModel.load(default_model_dir())


@pytest.fixture(scope="module")
def detector(model):
    return model.detector.build()


def _inside(face, x0, y0, x1, y1):
    cx, cy = face.center
    return x0 <= cx <= x1 and y0 <= cy <= y1


def test_astronaut(astronaut_gray, model, detector):
    res = search(astronaut_gray, model, detector, SearchOptions())
    assert len(res.faces) == 1
    # Eileen Collins' face: roughly x 170-240, y 60-150 in the 512x512 photo
    assert _inside(res.faces[0], 150, 40, 260, 170)
    assert res.n_fixations >= 1


def test_grace_hopper(grace_hopper_gray, model, detector):
    res = search(grace_hopper_gray, model, detector, SearchOptions())
    h, w = grace_hopper_gray.shape
    assert len(res.faces) == 1
    # her face is in the upper middle of the portrait
    assert _inside(res.faces[0], 0.25 * w, 0.05 * h, 0.8 * w, 0.6 * h)


def test_face_free_image_has_no_face(model, detector):
    from skimage import data as skdata  # a declared test dependency: provides face-free photos
    import cv2

    for img in (skdata.coffee(), skdata.rocket()):
        gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        res = search(gray, model, detector, SearchOptions())
        assert res.faces == (), f"false face at {res.faces}"
        assert res.no_face_probability > 0.5


def test_foveated_and_full_agree_on_astronaut(astronaut_gray, model, detector):
    a = search(astronaut_gray, model, detector, SearchOptions())
    b = full_scan(astronaut_gray, model, detector)
    assert np.hypot(a.map_cell[0] - b.map_cell[0], a.map_cell[1] - b.map_cell[1]) <= 1.5
