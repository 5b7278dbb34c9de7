"""Regression tests for the eye's bad cases of issue 10, on generated images (see
:mod:`tests.engine.bad_cases`), with each backend's shipped model through the engine's
front door, the way the service answers.

A case the shipped model still gets wrong is marked ``xfail(strict=True)`` with what it
does today: it fails loudly the day it is fixed, so the mark comes off with the fix.
"""

from __future__ import annotations

import numpy as np
import pytest

from service.engine.backend import Backend, SearchRequest
from service.eye.backends import backend_named
from service.eye.model import default_model_dir
from service.eye.results import SearchOptions

from .bad_cases import Case, large_centred_face, small_face_on_clutter

STRAY = {
    # a cascade box on the text outweighed the real face for the paper-model Haar eye
    "stray-text": ("hubble_deep_field", "text", 174, 358),
    "stray-page": ("gravel", "page", 513, 12),
}
SECOND = {
    # max_faces=3: a second "face" on the clutter that the full scan does not report
    "second-retina": ("rocket", "retina", 134, 115),
    "second-grass": ("page", "grass", 62, 157),
}
KNOWN = {
    ("haar", "stray-text"): "the calibrated Haar eye reports no face: the stray box is gone, the 65 px face is missed",
    ("haar", "stray-page"): "the calibrated Haar eye reports no face: the stray box is gone, the 65 px face is missed",
    # ("cnn", "second-retina") passes since the seventh session's padded-input glimpse (a stray at p 0.53 before)
}


def _backend(name: str) -> Backend:
    reason = backend_named(name).unavailable()
    if reason:
        pytest.skip(reason)
    return Backend.load(default_model_dir(name))


def _answer(backend: Backend, case: Case, max_faces: int = 1):
    return backend.answer(case.image, SearchRequest(options=SearchOptions(max_faces=max_faces, trace=False))).result


def _distance(face, case: Case) -> float:
    return float(np.hypot(face.box.x + face.box.w / 2 - case.center[0], face.box.y + face.box.h / 2 - case.center[1]))


def _params(cases: dict) -> list:
    out = []
    for detector in ("haar", "cnn"):
        for name in cases:
            why = KNOWN.get((detector, name))
            marks = [pytest.mark.xfail(strict=True, reason=why)] if why else []
            out.append(pytest.param(detector, name, marks=marks, id=f"{detector}-{name}"))
    return out


@pytest.mark.parametrize("detector, name", _params(STRAY))
def test_one_stray_box_does_not_become_the_face(detector, name):
    case = small_face_on_clutter(*STRAY[name])
    res = _answer(_backend(detector), case)
    assert res.faces, "the face was missed"
    assert _distance(res.faces[0], case) <= case.face_height / 2


@pytest.mark.parametrize("detector, name", _params({"large-0.46": 0.46, "large-0.60": 0.60}))
def test_a_large_centred_face_is_found(detector, name):
    case = large_centred_face(float(name.split("-")[1]))
    res = _answer(_backend(detector), case)
    assert res.faces, f"no face (P(no face) {res.no_face_probability:.2f})"
    assert _distance(res.faces[0], case) <= case.face_height / 3
    assert res.faces[0].probability >= 0.5


@pytest.mark.parametrize("detector, name", _params(SECOND))
def test_no_confident_second_face_on_clutter(detector, name):
    case = small_face_on_clutter(*SECOND[name])
    res = _answer(_backend(detector), case, max_faces=3)
    strays = [f.probability for f in res.faces if _distance(f, case) > case.face_height / 2]
    assert all(p < 0.5 for p in strays), f"faces on the clutter at p {strays}"
