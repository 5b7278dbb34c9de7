"""What the tracker carries from frame to frame: frames that change size (the same picture
at another resolution is followed on, another aspect ratio is a cut) and later faces."""

import cv2
import numpy as np

from service.eye.grid import Rect
from service.eye.tracking import FaceTracker, TrackerOptions
from service.eye.tracks import TrackBook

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
