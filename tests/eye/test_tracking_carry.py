"""What the tracker carries from frame to frame: frames that change size (the same picture
at another resolution is followed on, another aspect ratio is a cut) and later faces."""

import cv2
import pytest
import numpy as np

from service.eye.grid import Rect
from service.eye.tracking import FaceTracker, TrackerOptions
from service.eye.tracks import TrackBook
from tests.fakes import Squares

from .test_tracking import frame


def _scaled(img: np.ndarray, w: int, h: int) -> np.ndarray:
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_NEAREST)


def test_a_frame_at_another_resolution_keeps_the_face_and_its_identity(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=30))
    first = tr.step(frame((40, 150)))
    assert first.faces
    bigger = tr.step(_scaled(frame((44, 150)), 420, 420))
    assert not bigger.cut and bigger.mode == "track"
    assert bigger.faces[0].track_id == first.faces[0].track_id
    assert abs(bigger.faces[0].face.center[0] - 2 * 54) <= 30
    back = tr.step(frame((48, 150)))
    assert back.mode == "track" and back.faces[0].track_id == first.faces[0].track_id


def test_another_aspect_ratio_is_a_cut(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=30))
    first = tr.step(frame((40, 150)))
    wide = tr.step(_scaled(frame((40, 150)), 420, 210))
    assert wide.cut and wide.mode == "acquire"
    assert wide.faces and wide.faces[0].track_id != first.faces[0].track_id


def test_track_book_rescales_its_boxes():
    from service.eye.results import Face

    book = TrackBook()
    (a,) = book.assign((Face(Rect(10, 20, 30, 40), (25.0, 40.0), (0, 0), 0.9),))
    book.rescale(2.0, 2.0)
    assert book.tracks[0].box == Rect(20, 40, 60, 80)
    (b,) = book.assign((Face(Rect(22, 42, 60, 80), (52.0, 82.0), (0, 0), 0.9),))
    assert b.track_id == a.track_id


def test_a_later_face_is_carried_with_its_probability_not_a_whole_unit(synthetic_model, fake_detector):
    """Since session 14: a second face of max_faces=2 adds its probability to its cell's mass
    (it used to add 1, as much as the whole first face's posterior, so a stray second face
    carried itself from frame to frame)."""
    import dataclasses

    from service.eye.dynamics import PriorBelief
    from service.eye.results import Face

    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(max_faces=2))
    step = tr.step(frame((40, 150)))
    first = step.result.faces[0]
    stray = Face(Rect(160, 10, 20, 20), (170.0, 20.0), (17, 2), 0.2)
    result = dataclasses.replace(step.result, faces=(first, stray), fallback=False)
    n = synthetic_model.grid_size
    tr._carry(PriorBelief(np.ones((n, n)), 0.5), result)
    face = tr._state.face
    share = face[2, 17] / face.sum()
    assert abs(share - (0.2 + 1 / n**2) / 1.2) < 0.01


def test_a_later_round_is_judged_against_the_models_own_no_face_prior():
    """A carried belief sure of its first face (tiny no-face mass) must not make any leftover
    mass a second face: once the first face's cells are ruled out, "no other face" gets the
    given later prior."""
    from service.eye.dynamics import PriorBelief

    n = 21
    prior = np.full((n, n), 1e-4)
    prior[10, 10] = 1.0
    prior[3, 17] = 0.05  # where a stray was last frame
    mask = np.zeros((n, n), bool)
    mask[9:12, 9:12] = True
    carried = PriorBelief(prior, 0.01)
    carried.suppress(mask)
    later = PriorBelief(prior, 0.01, later_no_face_prior=0.5)
    later.suppress(mask)
    assert carried.no_face_probability < 0.02  # before: almost sure of "another face"
    assert later.no_face_probability == pytest.approx(0.5)
    assert later.face_probabilities()[3, 17] == pytest.approx(carried.face_probabilities()[3, 17] * 0.5 / 0.99)
    fresh = PriorBelief(prior, 0.01, later_no_face_prior=0.5)  # nothing ruled out: the carried prior
    assert fresh.no_face_probability == pytest.approx(0.01)


@pytest.mark.parametrize("every", [0, 3])
def test_a_face_that_appears_beside_a_followed_one_is_discovered(synthetic_model, every):
    pytest.importorskip("scipy")
    tr = FaceTracker(synthetic_model, Squares(),
                     TrackerOptions(max_faces=2, cut_threshold=255, discover_every=every))
    tr.step(frame((30, 150)))
    steps = [tr.step(frame((30 + 2 * t, 150), (160, 20))) for t in range(1, 6)]
    assert all(s.mode == "track" for s in steps)
    found_both = [len(s.faces) == 2 for s in steps]
    if every == 0:
        assert not any(found_both)  # the looks stay near the followed face
    else:
        assert found_both.index(True) <= every and all(found_both[found_both.index(True):])
