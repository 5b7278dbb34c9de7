"""A followed face looked at on every ``look_every``-th frame only, the frames between
answered from the prediction (:meth:`FaceTracker._predict`, :meth:`TrackBook.predict`)."""

import pytest

from service.eye.dynamics import Dynamics
from service.eye.grid import Rect
from service.eye.results import Face
from service.eye.tracking import FaceTracker, TrackerOptions
from service.eye.tracks import TrackBook

from .conftest import FaceAt
from .test_tracking import frame


class Counting(FaceAt):
    """:class:`FaceAt` that counts the patches it is run on."""

    def __init__(self) -> None:
        self.calls = 0

    def boxes(self, gray, min_size=0, max_size=0):
        self.calls += 1
        return super().boxes(gray, min_size, max_size)


def face_at(x: int, y: int, s: int = 20, p: float = 0.9) -> Face:
    return Face(Rect(x, y, s, s), (x + s / 2, y + s / 2), (0, 0), p)


def test_the_book_keeps_each_tracks_velocity_per_frame_and_predicts_with_it():
    book = TrackBook()
    book.assign((face_at(10, 50),))
    (seen,) = book.assign((face_at(22, 44),), frames=2)  # 12 px right, 6 up, over two frames
    assert book.tracks[0].velocity == pytest.approx((6.0, -3.0))
    (moved,) = book.predict((seen,), 1)
    assert (moved.track_id, moved.face.box) == (seen.track_id, Rect(28, 41, 20, 20))
    assert moved.face.center == pytest.approx((38.0, 51.0))
    (two,) = book.predict((seen,), 2)
    assert two.face.box == Rect(34, 38, 20, 20)
    assert book.tracks[0].box == Rect(22, 44, 20, 20)  # a prediction is not a sighting
    once = TrackBook()
    (new,) = once.assign((face_at(0, 0),))
    assert once.predict((new,), 3)[0].face.box == Rect(0, 0, 20, 20)  # a track seen once stands still


def test_the_velocity_is_rescaled_with_the_frames():
    book = TrackBook()
    book.assign((face_at(10, 10),))
    book.assign((face_at(16, 18),))
    book.rescale(0.5, 0.5)
    assert book.tracks[0].velocity == pytest.approx((3.0, 4.0))


def test_with_look_every_2_every_other_frame_is_predicted_without_the_detector(synthetic_model):
    detector = Counting()
    dynamics = Dynamics()
    tr = FaceTracker(synthetic_model, detector, TrackerOptions(look_every=2, dynamics=dynamics, predict_confirmed=False))
    steps, calls = [], []
    for t in range(7):
        before = detector.calls
        steps.append(tr.step(frame((40 + 6 * t, 150))))
        calls.append(detector.calls - before)
    assert [s.mode for s in steps] == ["acquire", "predict", "track", "predict", "track", "predict", "track"]
    assert all(c == 0 for c, s in zip(calls, steps) if s.mode == "predict")
    assert all(c > 0 for c, s in zip(calls, steps) if s.mode != "predict")
    assert {s.faces[0].track_id for s in steps} == {1}
    for t in (3, 5):  # moved on at the step seen between the last two looks (6 px per frame)
        before, now = steps[t - 1].faces[0].face, steps[t].faces[0].face
        assert now.box.x - before.box.x == pytest.approx(6, abs=1)
        assert now.center[0] == pytest.approx(40 + 6 * t + 10, abs=3)
        assert now.probability == pytest.approx(before.probability * dynamics.stay_probability(1))
        assert steps[t].result.map_cell == now.cell and steps[t].n_fixations == 0 and steps[t].detector_pixels == 0
        assert steps[t].elapsed == 1
    assert steps[6].elapsed == 2  # the look after a predicted frame applies both prediction steps


def test_a_cut_on_a_predicted_frame_acquires(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(look_every=3, cut_threshold=0.3))
    tr.step(frame((40, 150)))
    assert tr.step(frame((42, 150))).mode == "track"
    assert tr.step(frame((44, 150))).mode == "predict"
    cut = tr.step(frame((150, 30), level=120))
    assert cut.cut and cut.mode == "acquire"
    assert cut.faces and cut.faces[0].face.cell[1] < 5


def test_a_face_about_to_leave_the_frame_is_looked_at(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(look_every=3, predict_confirmed=False))
    steps = [tr.step(frame((x, 100))) for x in (168, 175, 182, 189)]
    assert [s.mode for s in steps] == ["acquire", "predict", "predict", "track"]
    assert {s.faces[0].track_id for s in steps} == {1}
    assert tr.book.tracks[0].velocity[0] == pytest.approx(7, abs=0.7)
    last = tr.step(frame((190, 100)))  # moved on a frame, the box would end past x = 210
    assert last.mode == "track" and last.faces


def test_a_face_just_acquired_is_looked_at_before_it_is_predicted(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(look_every=2))
    modes = [tr.step(frame((40 + 2 * t, 150))).mode for t in range(4)]
    assert modes == ["acquire", "track", "predict", "track"]
    assert tr.step(frame((160, 20))).mode == "predict"  # the face jumped (no cut): not seen yet
    assert tr.step(frame((160, 20))).mode == "reacquire"  # the look lost it, the whole frame found it elsewhere
    assert [tr.step(frame((160, 20))).mode for _ in range(2)] == ["track", "predict"]


def test_after_the_frames_change_size_the_face_is_looked_at_before_it_is_predicted(synthetic_model, fake_detector):
    import cv2

    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(look_every=2))
    def big(x):
        return cv2.resize(frame((x, 150)), (420, 420), interpolation=cv2.INTER_NEAREST)

    assert [tr.step(frame((40 + 2 * t, 150))).mode for t in range(2)] == ["acquire", "track"]
    after = tr.step(big(44))  # would be predicted, but the last answer's boxes are the old size's
    assert after.mode == "track" and after.faces[0].face.center[0] > 100
    assert tr.step(big(46)).mode == "predict"


def test_no_face_means_no_prediction_and_look_every_must_be_positive(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(look_every=2))
    assert tr.step(frame()).faces == ()
    assert tr.step(frame()).mode == "acquire"
    with pytest.raises(ValueError, match="look_every"):
        TrackerOptions(look_every=0)
    assert Dynamics(leak=0.1, vanish=0.2).stay_probability(2) == pytest.approx((0.9 * 0.8) ** 2)


def test_drift_moves_the_mass_by_whole_and_fractional_cells_and_keeps_it_at_the_borders():
    import numpy as np

    from service.eye.dynamics import drift

    a = np.zeros((5, 5))
    a[2, 1] = 1.0
    assert drift(a, 2, -1)[1, 3] == 1.0
    half = drift(a, 0.5, 0)
    assert half[2, 1] == pytest.approx(0.5) and half[2, 2] == pytest.approx(0.5)
    edge = drift(a, 10, 10)
    assert edge[4, 4] == pytest.approx(1.0) and edge.sum() == pytest.approx(1.0)
    b = np.random.default_rng(0).random((7, 7))
    assert drift(b, -1.3, 2.6).sum() == pytest.approx(b.sum())


def test_with_drift_the_look_after_predicted_frames_starts_where_the_face_went(synthetic_model, fake_detector,
                                                                               monkeypatch):
    import numpy as np

    from service.eye.track_search import TrackSearch

    starts = []
    local = TrackSearch.local

    def recording(self, image, detector, options, face, no_face, face_px, results):
        starts.append(np.unravel_index(np.argmax(face), face.shape))
        return local(self, image, detector, options, face, no_face, face_px, results)

    monkeypatch.setattr(TrackSearch, "local", recording)
    for drifts in (False, True):
        tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(look_every=3, drift=drifts))
        for x in [20 + 6 * t for t in range(7)]:  # 6 px (0.6 cells) a frame to the right
            tr.step(frame((x, 100)))
    plain, drifted = starts[: len(starts) // 2], starts[len(starts) // 2:]
    assert len(plain) == 2  # the looks on frames 3 and 6
    assert drifted[1][1] - plain[1][1] >= 1  # three frames at the seen 0.6 cells a frame
    assert drifted[1][0] == plain[1][0]
