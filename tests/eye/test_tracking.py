import numpy as np
import pytest

from service.eye.grid import Rect
from service.eye.results import Face
from service.eye.tracking import FaceTracker, TrackerOptions
from service.eye.tracks import TrackBook, affinity, iou
from tests.fakes import BoxDetector, Squares


def frame(*squares, size=210, level=0):
    """A dark frame with bright 20x20 squares at the given top-left corners."""
    img = np.full((size, size), level, np.uint8)
    for x, y in squares:
        img[y:y + 20, x:x + 20] = 255
    return img


def test_a_moving_face_is_followed_with_cheap_looks(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector)
    steps = [tr.step(frame((40 + 6 * t, 150))) for t in range(8)]
    assert steps[0].mode == "acquire"
    assert all(s.mode == "track" for s in steps[1:])
    assert {s.faces[0].track_id for s in steps} == {1}
    for t, s in enumerate(steps[1:], 1):
        cx = 40 + 6 * t + 10
        assert abs(s.faces[0].face.center[0] - cx) <= 15
    assert max(s.detector_pixels for s in steps[1:]) < steps[0].detector_pixels / 4


def test_a_lost_face_is_searched_for_in_the_whole_frame(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=255))
    tr.step(frame((40, 150)))
    tr.step(frame((44, 150)))
    jumped = tr.step(frame((160, 20)))  # not a cut by the (disabled) test, but far from the belief
    assert jumped.mode == "reacquire"
    assert jumped.faces and jumped.faces[0].face.cell[1] < 5
    gone = tr.step(frame())
    assert gone.faces == ()
    assert tr.step(frame((160, 20))).mode == "acquire"


def test_a_cut_resets_the_belief_and_the_identities(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=0.3))
    first = tr.step(frame((40, 150)))
    cut = tr.step(frame((150, 30), level=120))
    assert cut.cut and cut.mode == "acquire"
    assert cut.faces[0].track_id != first.faces[0].track_id
    assert not tr.step(frame((152, 30), level=120)).cut


def test_two_faces_keep_their_identities(synthetic_model):
    pytest.importorskip("scipy")
    tr = FaceTracker(synthetic_model, Squares(), TrackerOptions(max_faces=2))
    ids = []
    for t in range(5):
        s = tr.step(frame((30 + 4 * t, 30), (150, 140 - 4 * t)))
        assert len(s.faces) == 2
        ids.append({f.track_id: f.face.center[0] < 105 for f in s.faces})
    assert all(i == ids[0] for i in ids)


def test_the_tracker_refuses_patch_models_and_bad_options(synthetic_model, fake_detector):
    import dataclasses
    from types import SimpleNamespace

    obs = synthetic_model.observation
    patchy = dataclasses.replace(synthetic_model, observation=SimpleNamespace(kind="patch", n=obs.n, n_symbols=obs.n_symbols))
    with pytest.raises(ValueError, match="per-fixation"):
        FaceTracker(patchy, fake_detector)
    with pytest.raises(ValueError):
        TrackerOptions(min_window=4)
    with pytest.raises(ValueError):
        TrackerOptions(max_faces=0)


def face(x, y, s=20):
    return Face(Rect(x, y, s, s), (x + s / 2, y + s / 2), (0, 0), 0.9)


def test_track_book_matches_by_overlap_and_starts_new_tracks():
    book = TrackBook(max_missed=1)
    a, b = book.assign((face(0, 0), face(100, 100)))
    assert (a.track_id, b.track_id) == (1, 2)
    c, d = book.assign((face(102, 101), face(3, 2)))
    assert (c.track_id, d.track_id) == (2, 1)
    (e,) = book.assign((face(300, 300),))
    assert e.track_id == 3
    book.assign(())
    (f,) = book.assign((face(1, 1),))
    assert f.track_id == 4  # track 1 was unseen for 2 frames > max_missed


def test_box_affinity():
    assert iou(Rect(0, 0, 10, 10), Rect(5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert iou(Rect(0, 0, 10, 10), Rect(20, 0, 10, 10)) == 0
    assert 0 < affinity(Rect(0, 0, 10, 10), Rect(8, 5, 10, 10)) < 1 < affinity(Rect(0, 0, 10, 10), Rect(2, 0, 10, 10))
    assert affinity(Rect(0, 0, 10, 10), Rect(50, 0, 10, 10)) == 0


def test_a_hint_starts_the_search_near_the_last_face(synthetic_model, fake_detector):
    from service.eye.search import search
    from service.eye.track_search import FaceHint, TrackSearch, search_from_hint

    img = frame((40, 150))
    ts = TrackSearch(synthetic_model)
    plain = search(img, synthetic_model, fake_detector)
    near = search_from_hint(img, ts, fake_detector, plain_options(), FaceHint(box=Rect(36, 148, 20, 20)))
    assert near.faces and abs(near.faces[0].center[0] - 50) <= 10
    assert near.detector_pixels < plain.detector_pixels / 4
    far = search_from_hint(img, ts, fake_detector, plain_options(), FaceHint(cell=(18, 2)))
    assert far.faces and far.faces[0].cell == plain.faces[0].cell  # the look lost it: the whole image was searched
    assert far.detector_pixels > near.detector_pixels
    with pytest.raises(ValueError):
        search_from_hint(img, ts, fake_detector, plain_options(), FaceHint(cell=(21, 0)))
    with pytest.raises(ValueError):
        search_from_hint(img, ts, fake_detector, plain_options(), FaceHint(box=Rect(500, 500, 20, 20)))
    with pytest.raises(ValueError):
        FaceHint()


def plain_options():
    from service.eye.results import SearchOptions

    return SearchOptions(trace=False)


def test_the_engine_takes_a_hint(synthetic_model):
    from service.engine.backend import Backend, SearchRequest
    from service.eye.detectors import ImageError
    from service.eye.track_search import FaceHint
    from tests.eye.conftest import FaceAt
    from tests.fakes import GivenDetector
    import dataclasses

    backend = Backend(dataclasses.replace(synthetic_model, detector=GivenDetector(detector=FaceAt())))
    img = frame((40, 150))
    plain = backend.answer(img).result
    hinted = backend.answer(img, SearchRequest(hint=FaceHint(cell=(5, 16)))).result
    assert hinted.faces[0].cell == (5, 16) and hinted.detector_pixels < plain.detector_pixels  # the square centre (50, 160)
    with pytest.raises(ImageError, match="outside"):
        backend.answer(img, SearchRequest(hint=FaceHint(box=Rect(300, 10, 5, 5))))


def test_tracking_looks_refuse_the_patch_model_clearly():
    """Its tables are indexed by the model's own scales, which a tracking window is not."""
    import dataclasses

    from service.eye.local_look import local_model, local_plan
    from service.eye.model import untrained_model
    from service.eye.patch_observation import PatchObservationModel

    base = untrained_model()
    patch = dataclasses.replace(
        base, observation=PatchObservationModel(np.ones((4, 2, 21, 21, base.fovea.n_symbols)), base.fovea.scales)
    )
    plan = local_plan(base, 210, 210, 7, (20, 20))
    with pytest.raises(ValueError, match="per-fixation"):
        local_model(patch, plan)
    assert local_model(base, plan).observation.kind == "fixation"


def fading(t, size=210):
    """Frame t of a scene whose light rises (4 grey levels a frame) over a horizontal ramp,
    a face square at a fixed place in the frame."""
    x = np.arange(size)
    img = np.broadcast_to((20 + 0.4 * x + 4 * t).clip(0, 255).astype(np.uint8), (size, size)).copy()
    img[150:170, 40:60] = 255
    return img


FADE_CUT = 0.4
"""A cut threshold between the fade's neighbouring frames (scores 0.09-0.22) and frames 12 apart (0.74)."""


def test_skipped_frames_keep_a_fading_scene_tracked(synthetic_model, fake_detector):
    """Frames searched 12 apart differ like a cut; told of the frames between them, the
    tracker compares neighbours and keeps tracking (and predicts once per frame)."""
    opts = TrackerOptions(cut_threshold=FADE_CUT)
    blind = FaceTracker(synthetic_model, fake_detector, opts)
    blind.step(fading(0))
    assert blind.step(fading(12)).cut
    told = FaceTracker(synthetic_model, fake_detector, opts)
    told.step(fading(0))
    for t in range(1, 12):
        assert not told.skip(fading(t)[::8, ::8])  # any resolution: only a small thumbnail's histogram is taken
    s = told.step(fading(12))
    assert not s.cut and s.mode == "track" and s.elapsed == 12 and s.faces
    assert told.step(fading(13)).elapsed == 1


def test_a_cut_among_skipped_frames_makes_the_next_frame_acquire(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=0.3))
    tr.step(frame((40, 150)))
    assert tr.skip(frame((150, 30), level=120))
    s = tr.step(frame((152, 30), level=120))
    assert s.cut and s.mode == "acquire" and s.elapsed == 2


def test_a_skipped_frame_without_pixels_breaks_the_chain_of_cut_tests(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=FADE_CUT))
    tr.step(fading(0))
    assert not tr.skip()  # unseen: the next frame is not compared across it
    s = tr.step(fading(12))
    assert not s.cut and s.elapsed == 2


def test_the_cut_signature_subsamples_a_large_frame_and_hardly_depends_on_resolution():
    import cv2

    from service.eye.cut_test import CUT_BINS, CUT_THUMBNAIL, cut_score, cut_signature

    rng = np.random.default_rng(0)
    big = cv2.resize(rng.integers(0, 256, (5, 8), dtype=np.uint8), (1280, 720), interpolation=cv2.INTER_CUBIC)
    sig = cut_signature(big)
    assert sig.shape == (CUT_BINS,) and sig.dtype == np.float32 and sig.sum() == pytest.approx(1.0)
    thumb = cv2.resize(np.ascontiguousarray(big[2::5, 2::5]), CUT_THUMBNAIL, interpolation=cv2.INTER_AREA)
    expected = cv2.calcHist([thumb], [0], None, [CUT_BINS], [0, 256]).ravel()
    np.testing.assert_allclose(sig, expected / expected.sum(), rtol=1e-6)
    eighth = cv2.resize(big, (160, 90), interpolation=cv2.INTER_AREA)  # as a 1/8 decode
    assert cut_score(sig, cut_signature(eighth)) < 0.05  # far below the fitted threshold
    other = cv2.resize(rng.integers(0, 256, (5, 8), dtype=np.uint8), (1280, 720), interpolation=cv2.INTER_CUBIC) // 2
    assert cut_score(sig, cut_signature(other)) > 0.3  # another, darker scene
    assert cut_score(sig, sig) == pytest.approx(0.0, abs=1e-6)


class ScriptedWide:
    """Stands in for the whole-frame search: answers as told (a full scan's faces when
    ``fallback``), records whether the fallback was allowed, believes nothing."""

    def __init__(self, searches, answers):
        self.searches, self.answers, self.options = searches, list(answers), []

    @property
    def allowed(self):
        """Per call, whether its options allowed the full-scan fallback."""
        return [o.fallback == "full" for o in self.options]

    @property
    def scores(self):
        """Per call, its options' ``fallback_score``."""
        return [o.fallback_score for o in self.options]

    def __call__(self, image, detector, options, results, plan=None, start=None):
        from service.eye.dynamics import PriorBelief
        from service.eye.results import SearchResult

        self.options.append(options)
        faces, fallback = self.answers.pop(0)
        scanned = fallback and options.fallback == "full"
        n = self.searches.model.grid_size
        results.append(SearchResult("mipomdp", (210, 210), faces if scanned or not fallback else (), (0, 0), 0.1, 0.9,
                                    1.0, fallback=scanned))
        belief = PriorBelief(np.ones((n, n)), 0.9)
        belief.evidence[0, 0] = 5.0  # the eye's own (failed) posterior points at cell (0, 0)
        return belief


def scan_face(x, y, p=0.9, s=20):
    from service.eye.grid import Grid

    return Face(Rect(x, y, s, s), (x + s / 2, y + s / 2), Grid(210, 210, 21).cell_of(x + s / 2, y + s / 2), p)


def scripted_tracker(synthetic_model, fake_detector, answers, **kw):
    from service.eye.results import SearchOptions

    opts = TrackerOptions(cut_threshold=255, wide=SearchOptions(trace=False, fallback="full"), **{"sweep_every": 1, **kw})
    tr = FaceTracker(synthetic_model, fake_detector, opts)
    wide = ScriptedWide(tr._searches, answers)
    tr._searches.wide = wide
    return tr, wide


def test_after_a_full_scan_the_next_look_starts_at_the_scans_face(synthetic_model, fake_detector):
    """The eye's posterior had found nothing: carrying it would send the look to (0, 0)."""
    tr, _ = scripted_tracker(synthetic_model, fake_detector, [((scan_face(140, 140),), True)])
    first = tr.step(frame((140, 140)))
    assert first.result.fallback and first.faces
    assert np.unravel_index(np.argmax(tr._state.face), tr._state.face.shape) == (15, 15)  # (row, col) of the scan's face
    s = tr.step(frame((142, 140)))
    assert s.mode == "track" and s.faces and abs(s.faces[0].face.center[0] - 152) <= 12


def test_a_scans_weak_faces_are_dropped_and_an_empty_scan_waits(synthetic_model, fake_detector):
    weak = (scan_face(140, 140, p=0.3),)
    tr, wide = scripted_tracker(synthetic_model, fake_detector, [(weak, True)] * 6, scan_min_probability=0.5, scan_gap=2)
    steps = [tr.step(frame()) for _ in range(5)]
    assert all(s.faces == () for s in steps)  # a 0.3 face from the scan is not reported
    assert wide.allowed == [True, False, False, True, False]  # after an empty scan, 2 frames without one
    cut = scripted_tracker(synthetic_model, fake_detector, [(weak, True)] * 2, scan_min_probability=0.5, scan_gap=2)
    cut[0].step(frame())
    cut[0]._state.cut_pending = True  # a cut re-opens the scan at once
    cut[0].step(frame())
    assert cut[1].allowed == [True, True]


def test_a_scans_face_among_weak_strays_is_kept_by_its_boxs_score(synthetic_model, fake_detector):
    """A 0.91 box among strays has a share of 0.43 in the scan: dropped by the share, kept by
    ``scan_min_score`` (default 0.5) for a model that bins scores, never for one that does not (the cascade's)."""
    import dataclasses

    diluted = (dataclasses.replace(scan_face(140, 140, p=0.43), score=0.91),)
    stray = (dataclasses.replace(scan_face(140, 140, p=0.43), score=0.3),)
    from service.eye.fovea import FoveaOptions
    from service.eye.model import untrained_model

    scored = untrained_model(fovea=FoveaOptions(confidence_bins=(0.2, 0.5, 0.8)))
    assert not synthetic_model.fovea.confidence_bins
    for model, faces, kw, kept in [
        (scored, diluted, {"scan_min_score": 0.0}, False),  # off: the share alone
        (scored, diluted, {}, True),  # the default, 0.5
        (scored, stray, {"scan_min_score": 0.5}, False),
        (synthetic_model, diluted, {"scan_min_score": 0.5}, False),  # no score bins: the share alone
    ]:
        tr, _ = scripted_tracker(model, fake_detector, [(faces, True)], scan_min_probability=0.5, **kw)
        assert bool(tr.step(frame()).faces) is kept


def test_a_new_scenes_face_on_weak_boxes_is_checked_by_the_scan(synthetic_model, fake_detector):
    """``verify_score`` reaches the new scene's whole-frame search (as its ``fallback_score``)
    for a model that bins scores, never for the cascade's kind; later frames' searches
    (no scan) do not carry it."""
    from service.eye.fovea import FoveaOptions
    from service.eye.model import untrained_model
    from service.eye.results import SearchOptions

    scored = untrained_model(fovea=FoveaOptions(confidence_bins=(0.2, 0.5, 0.8)))
    for model, expected in [(scored, 0.7), (synthetic_model, 0.0)]:
        opts = TrackerOptions(cut_threshold=255, wide=SearchOptions(trace=False), verify_score=0.7, sweep_every=1)
        tr = FaceTracker(model, fake_detector, opts)
        wide = ScriptedWide(tr._searches, [((), True), ((), True)])
        tr._searches.wide = wide
        tr.step(frame())
        tr.step(frame())  # no face followed, no cut: the whole-frame search without the scan
        assert wide.allowed == [True, False] and wide.scores == [expected, 0.0]
    with pytest.raises(ValueError):
        TrackerOptions(verify_score=-0.1)


@pytest.mark.parametrize("verify", [False, True])
def test_a_lost_faces_search_is_checked_by_the_scan_when_asked(synthetic_model, fake_detector, verify):
    """``verify_reacquire``: the whole-frame search after a lost look may scan, as a new
    scene's does; without it, only the new scene's does. An empty scan waits ``scan_gap``."""
    from service.eye.results import SearchOptions

    opts = TrackerOptions(cut_threshold=255, wide=SearchOptions(trace=False), sweep_every=1, scan_gap=5,
                          verify_reacquire=verify)
    tr = FaceTracker(synthetic_model, fake_detector, opts)
    wide = tr._searches.wide = ScriptedWide(tr._searches, [((scan_face(140, 140),), True), ((), True), ((), True)])
    assert tr.step(frame((140, 140))).faces  # the new scene's scan finds the face
    lost = tr.step(frame())  # the look finds nothing there: a lost face, searched for in the whole frame
    assert lost.mode == "reacquire" and wide.allowed == [True, verify]
    tr._state.face = tr._state.seen = None
    tr.step(frame())  # no face followed: a plain whole-frame search, never a scan
    assert wide.allowed[-1] is False


def test_verify_probability_reaches_a_new_scenes_scan_for_the_cascades_kind_only(synthetic_model, fake_detector):
    """``verify_probability`` becomes the new scene's ``fallback_probability`` for a model
    without score bins (the cascade's kind), never for one with them (checked by
    ``verify_score``); later frames' whole-frame searches do not carry it."""
    from service.eye.fovea import FoveaOptions
    from service.eye.model import untrained_model
    from service.eye.results import SearchOptions

    scored = untrained_model(fovea=FoveaOptions(confidence_bins=(0.2, 0.5, 0.8)))
    for model, expected in [(synthetic_model, 0.7), (scored, 0.0)]:
        opts = TrackerOptions(cut_threshold=255, wide=SearchOptions(trace=False), verify_probability=0.7, sweep_every=1)
        tr = FaceTracker(model, fake_detector, opts)
        wide = tr._searches.wide = ScriptedWide(tr._searches, [((), True), ((), True)])
        tr.step(frame())
        tr.step(frame())
        assert [o.fallback_probability for o in wide.options] == [expected, 0.0]
    with pytest.raises(ValueError):
        TrackerOptions(verify_probability=1.1)


def test_with_verify_keeps_eye_a_checked_scene_keeps_the_eyes_face_when_the_scan_keeps_none(synthetic_model,
                                                                                             fake_detector):
    """A new scene's check scanned (the eye's face at p 0.55 recorded as ``eye_faces``) and the
    scan's only face has a share of 0.3 (under ``scan_min_probability``): no face by default, the
    eye's face with ``verify_keeps_eye``; a later frame's scan (not a new scene) never keeps it."""
    import dataclasses

    from service.eye.dynamics import PriorBelief
    from service.eye.results import SearchResult

    eye = dataclasses.replace(scan_face(60, 60, p=0.55), raw_probability=0.55)
    weak_scan = (scan_face(140, 140, p=0.3),)
    for keeps, expected in ((False, ()), (True, (eye.cell,))):
        tr, _ = scripted_tracker(synthetic_model, fake_detector, [], scan_min_probability=0.5, verify_keeps_eye=keeps)

        def checked(image, detector, options, results, plan=None, start=None):
            results.append(SearchResult("mipomdp", (210, 210), weak_scan, (0, 0), 0.1, 0.9, 1.0, fallback=True,
                                        eye_faces=(eye,)))
            return PriorBelief(np.ones((21, 21)), 0.9)

        tr._searches.wide = checked
        first = tr.step(frame())
        assert tuple(f.face.cell for f in first.faces) == expected
        tr._state.face = None  # no face followed: the next frame's whole-frame search (and its scan)
        later = tr.step(frame())
        assert later.mode == "acquire" and later.faces == ()


def test_scan_scale_reaches_every_whole_frame_scan_of_the_tracker(synthetic_model, fake_detector):
    """``scan_scale`` is the scale of the new scene's scan and of ``wide``'s fallback scans."""
    from service.eye.results import SearchOptions

    for wide_opts in (SearchOptions(trace=False), SearchOptions(trace=False, fallback="full", fallback_scale=0.8)):
        opts = TrackerOptions(cut_threshold=255, wide=wide_opts, scan_scale=0.5, sweep_every=1, scan_gap=0)
        tr = FaceTracker(synthetic_model, fake_detector, opts)
        wide = tr._searches.wide = ScriptedWide(tr._searches, [((), True), ((), True)])
        tr.step(frame())  # the first frame: the new scene's scan
        tr.step(frame())  # no face, no cut: wide's own fallback, if any
        scales = [(o.fallback, o.fallback_scale) for o in wide.options]
        assert scales[0] == ("full", 0.5) and scales[1] == (wide_opts.fallback, 0.5)
    for bad in (0.0, 1.2):
        with pytest.raises(ValueError):
            TrackerOptions(scan_scale=bad)


def test_a_tall_box_sizes_the_next_look_by_its_width_when_asked(synthetic_model, fake_detector):
    """A scan's face in a 20 x 30 box: followed as 30 px by its longer side, as 20 by its width."""
    import dataclasses

    tall = (dataclasses.replace(scan_face(140, 140), box=Rect(140, 140, 20, 30)),)
    for side, px in (("longer", 30.0), ("width", 20.0)):
        tr, _ = scripted_tracker(synthetic_model, fake_detector, [(tall, True)], face_side=side)
        tr.step(frame((140, 140)))
        assert tr._state.face_px == px
    from service.eye.grid import Grid
    from service.eye.track_search import FaceHint

    hint = FaceHint(box=Rect(140, 140, 20, 30))  # a previous answer's box: sized the same way
    assert hint.face_px(Grid(210, 210, 21), TrackerOptions()) == 20.0
    assert hint.face_px(Grid(210, 210, 21), TrackerOptions(face_side="longer")) == 30.0
    with pytest.raises(ValueError):
        TrackerOptions(face_side="height")


def test_the_full_scan_gives_each_face_its_best_boxs_score(synthetic_model):
    from service.eye.baseline import full_scan

    class Scored(BoxDetector):
        def detect_scored(self, gray, min_size=0, max_size=0):
            boxes = np.array([[130, 130, 20, 20], [135, 132, 20, 20], [10, 10, 20, 20]], np.int32)
            return boxes, np.array([0.4, 0.9, 0.3])

    res = full_scan(np.zeros((210, 210), np.uint8), synthetic_model, Scored(), min_votes=1)
    assert res.faces[0].score == pytest.approx(0.9)
    assert res.faces[0].probability == pytest.approx(1.3 / 1.6)  # the share of all box scores in its cell


def test_a_finer_tracking_look_renders_a_small_face_larger():
    from service.eye.model import untrained_model

    import dataclasses
    base = untrained_model()
    model = dataclasses.replace(base, fovea=dataclasses.replace(base.fovea, max_patch=(800, 600), min_face_px=24))
    coarse = local_plan_of(model, finer=False)
    fine = local_plan_of(model, finer=True)
    assert coarse.shrink[0] == pytest.approx(24 / 20)  # never finer than the model's 24 px at a 20 px window
    assert fine.shrink[0] == pytest.approx(1.0) and fine.sizes[0][0] > coarse.sizes[0][0]


def local_plan_of(model, finer):
    from service.eye.local_look import local_plan

    return local_plan(model, 1280, 720, 5, (20, 20), min_face_px=16, finer=finer)


def test_while_no_face_is_followed_the_whole_frame_is_searched_every_nth_frame(synthetic_model, fake_detector):
    tr = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=255, sweep_every=3, sweep_window=9, scan_new_scene=False))
    empty = [tr.step(frame()) for _ in range(6)]
    assert all(s.mode == "acquire" and not s.faces for s in empty)
    wide = [s.detector_pixels for s in empty]
    assert wide[1] < wide[0] and wide[2] < wide[0] and wide[3] == wide[0]  # sweeps between whole searches
    back = [tr.step(frame((150, 150))) for _ in range(3)]  # a face comes (back) into view
    assert any(s.faces for s in back)
    every = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=255, sweep_every=1, scan_new_scene=False))
    assert len({every.step(frame()).detector_pixels for _ in range(3)}) == 1


def test_without_reacquire_at_once_a_lost_face_is_searched_for_on_the_next_frame(synthetic_model, fake_detector):
    at_once = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=255))
    later = FaceTracker(synthetic_model, fake_detector, TrackerOptions(cut_threshold=255, reacquire_at_once=False))
    for tr in (at_once, later):
        first = tr.step(frame((40, 150)))
        tr.step(frame((44, 150)))
    lost = later.step(frame((160, 20)))  # far from the belief: the look loses it
    assert (lost.mode, lost.faces) == ("track", ())
    assert lost.detector_pixels < first.detector_pixels / 4  # the look alone, no whole-frame search
    searched = later.step(frame((160, 20)))
    assert searched.mode == "acquire"  # the whole frame, not a sweep at the lost belief
    assert searched.detector_pixels >= first.detector_pixels / 2  # the whole frame, not a sweep (a 9-cell look)
    assert searched.faces and searched.faces[0].face.cell[1] < 5
