"""Tracking on frames decoded at a JPEG reduction: only as coarse as every search of the
next step allows (the whole-frame search, the look near the followed face, the sweep)."""

import dataclasses

import cv2
import numpy as np
import pytest

from service.engine.backend import Backend, SearchRequest
from service.eye.grid import Rect
from service.eye.images import ReducedImage
from service.eye.results import SearchOptions
from service.eye.track_search import FaceHint
from service.eye.tracking import FaceTracker, TrackerOptions
from tests.fakes import BoxDetector, GivenDetector

W, H = 1280, 720


def bounded(model):
    """The model with one bounded glimpse of a 720p frame, shrunk 3.2x (a 1/2 decode will do)."""
    return dataclasses.replace(model, fovea=dataclasses.replace(model.fovea, max_patch=(400, 300), min_face_px=60))


def frame720(x, y, side):
    img = np.zeros((H, W), np.uint8)
    img[y:y + side, x:x + side] = 255
    return img


def halved(gray):
    return ReducedImage(cv2.resize(gray, (W // 2, H // 2), interpolation=cv2.INTER_AREA), 2, W, H)


def test_the_tracker_asks_for_full_resolution_only_near_a_small_face(synthetic_model, fake_detector):
    model = bounded(synthetic_model)
    wide = model.plan(W, H, fake_detector.window).reduction
    assert wide >= 2
    small = FaceTracker(model, fake_detector, TrackerOptions(cut_threshold=255, scan_new_scene=False))
    assert small.reduction(W, H) == wide  # nothing followed yet: the whole-frame search's
    assert small.step(frame720(600, 300, 30)).faces
    assert small.reduction(W, H) == 1  # the look renders a 30 px face at 40 px: full resolution
    large = FaceTracker(model, fake_detector, TrackerOptions(cut_threshold=255, scan_new_scene=False))
    assert large.step(frame720(500, 200, 240)).faces
    assert large.reduction(W, H) == wide
    scan = FaceTracker(model, fake_detector, TrackerOptions(wide=SearchOptions(trace=False, fallback="full")))
    assert scan.reduction(W, H) == 1  # the full scan needs every pixel
    with pytest.raises(ValueError, match="full-resolution"):
        scan.step(halved(frame720(500, 200, 240)))


def test_a_reduced_frame_is_followed_like_the_full_one(synthetic_model, fake_detector):
    model = bounded(synthetic_model)
    full = FaceTracker(model, fake_detector, TrackerOptions(cut_threshold=255, scan_new_scene=False))
    reduced = FaceTracker(model, fake_detector, TrackerOptions(cut_threshold=255, scan_new_scene=False))
    for x in (500, 520, 540):
        img = frame720(x, 200, 240)
        a, b = full.step(img), reduced.step(halved(img))
        assert a.mode == b.mode and a.faces and b.faces
        assert a.faces[0].face.cell == b.faces[0].face.cell
        assert abs(a.faces[0].face.center[0] - b.faces[0].face.center[0]) <= 4
    assert b.mode == "track"


def test_a_hint_near_a_small_face_is_decoded_in_full(synthetic_model, fake_detector):
    backend = Backend(dataclasses.replace(bounded(synthetic_model), detector=GivenDetector(detector=fake_detector)))
    plain = backend.reduction(W, H)
    assert plain >= 2
    assert backend.reduction(W, H, SearchRequest(hint=FaceHint(box=Rect(600, 300, 30, 30)))) == 1
    assert backend.reduction(W, H, SearchRequest(hint=FaceHint(box=Rect(500, 200, 240, 240)))) == plain


def test_the_websocket_decodes_each_frame_at_the_trackers_reduction(synthetic_model, fake_detector):
    from service.api.track_routes import track_frame
    from service.engine.decode import ImageLimits

    model = bounded(synthetic_model)
    data = cv2.imencode(".jpg", frame720(600, 300, 30))[1].tobytes()
    seen = {}
    for decode_reduced in (True, False):
        backend = Backend(dataclasses.replace(model, detector=GivenDetector(detector=fake_detector)),
                          decode_reduced=decode_reduced)
        tracker = FaceTracker(model, fake_detector, TrackerOptions(cut_threshold=255, scan_new_scene=False))
        step, seen[decode_reduced] = tracker.step, []
        tracker.step = lambda image, log=seen[decode_reduced], step=step: (log.append(image.reduction), step(image))[1]
        answers = [track_frame(tracker, backend, data, ImageLimits(), i) for i in range(2)]
        assert all(a.faces and not a.skipped for a in answers) and answers[0].width == W
    assert seen[True] == [model.plan(W, H, fake_detector.window).reduction, 1]  # then a small face is followed
    assert seen[False] == [1, 1]


class AtLeastWindow(BoxDetector):
    """Bright pixels as boxes, as the fake detector, but only a blob at least as large as the
    window: a face shrunk below it is not seen (as by a real detector)."""

    def boxes(self, gray, min_size=0, max_size=0):
        ys, xs = np.nonzero(gray > 200)
        if len(xs) == 0 or min(xs.max() - xs.min(), ys.max() - ys.min()) + 1 < self.window[0]:
            return np.zeros((0, 4), np.int32)
        return np.array([[xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]] * 3, np.int32)


@pytest.mark.parametrize("sweep_face_px, keep_at, finds", [(0.0, 0.5, False), (30.0, 0.5, True), (30.0, 0.99, False)])
def test_a_finer_sweep_finds_a_face_too_small_for_the_whole_frame_glimpse(synthetic_model, sweep_face_px, keep_at, finds):
    """... and keeps it only at ``sweep_min_probability`` (here the sweep finds it at a posterior of about 0.93)."""
    model, detector = bounded(synthetic_model), AtLeastWindow()
    options = TrackerOptions(cut_threshold=255, scan_new_scene=False, sweep_face_px=sweep_face_px, sweep_min_probability=keep_at, sweep_window=9)
    tr = FaceTracker(model, detector, options)
    img = frame720(600, 300, 30)  # 30 px: 9 px in the 3.2x glimpse, under the detector's 20 px
    first = tr.step(img)
    assert first.mode == "acquire" and not first.faces
    assert (tr.reduction(W, H) == 1) == (sweep_face_px > 0)  # a finer sweep is next: it needs the full frame
    swept = [tr.step(img) for _ in range(8)]  # one look per swept frame: the tiling reaches it in 8
    assert swept[0].mode == "acquire"
    assert any(s.faces for s in swept) == finds
    if finds:
        assert tr.reduction(W, H) == 1  # the followed 30 px face is looked at in full
        assert tr.step(img).mode == "track"


@pytest.mark.parametrize("scan", [False, True])
def test_a_new_scene_is_scanned_whole_when_its_glimpse_sees_no_face(synthetic_model, scan):
    """``scan_new_scene``: the face too small for the glimpse is found on the cut frame itself
    (and on the first frame), by the full scan; without it, not on that frame."""
    model, detector = bounded(synthetic_model), AtLeastWindow()
    tr = FaceTracker(model, detector, TrackerOptions(cut_threshold=0.3, scan_new_scene=scan))
    assert (tr.reduction(W, H) == 1) == scan  # any frame may be a cut: full resolution throughout
    small = frame720(600, 300, 30)
    first = tr.step(small)
    assert first.mode == "acquire" and bool(first.faces) == scan
    if scan:
        cx, cy = first.faces[0].face.center
        assert first.result.fallback and abs(cx - 615) < 40 and abs(cy - 315) < 40
    tr.reset()
    tr.step(np.full((H, W), 128, np.uint8))  # a face-free scene, then a cut to the small face
    cut = tr.step(small)
    assert cut.cut and bool(cut.faces) == scan
    if scan:
        with pytest.raises(ValueError, match="full-resolution"):
            tr.step(halved(small))


@pytest.mark.parametrize("rescan", [False, True])
def test_a_reduced_new_scene_scan_that_sees_no_face_is_followed_by_every_pixel(synthetic_model, rescan):
    """``rescan_full``: the 30 px face, 15 px in the half-scale scan (under the detector's
    window), is found on the first frame by the scan of every pixel; a 60 px face is found by
    the reduced scan, and no second scan runs."""
    model, detector = bounded(synthetic_model), AtLeastWindow()
    assert 15 < detector.window[0] <= 30
    options = TrackerOptions(cut_threshold=255, scan_scale=0.5, rescan_full=rescan)
    small = FaceTracker(model, detector, options).step(frame720(600, 300, 30))
    assert small.mode == "acquire" and small.result.fallback and bool(small.faces) == rescan
    if rescan:
        cx, cy = small.faces[0].face.center
        assert abs(cx - 615) < 40 and abs(cy - 315) < 40
    large = {r: FaceTracker(model, detector, dataclasses.replace(options, rescan_full=r)).step(frame720(600, 300, 60))
             for r in (False, True)}
    assert large[True].faces and large[True].result.fallback
    assert large[True].detector_pixels == large[False].detector_pixels  # the reduced scan's answer stood
    assert small.detector_pixels > large[False].detector_pixels or not rescan  # both scans counted


def test_a_reduced_scans_face_on_weak_boxes_is_checked_by_every_pixel(synthetic_model):
    """``rescan_min_score``: with a model that bins detector scores, the reduced scan's face
    stands only if its best box reaches the bar (a stray of 0.6 does not stand at 0.8); a model
    without scores keeps any face the scan keeps."""
    from service.eye.results import Face, SearchResult
    from service.eye.track_search import TrackSearch

    scored = dataclasses.replace(synthetic_model, fovea=dataclasses.replace(synthetic_model.fovea, confidence_bins=(0.5,)))

    def answer(score):
        face = Face(Rect(100, 100, 40, 40), (120.0, 120.0), (2, 2), 0.9, 0.9, 1, score=score)
        return SearchResult("mipomdp", (W, H), (face,), (2, 2), 0.9, 0.0, 0.0, fallback=True)

    options = TrackerOptions(scan_scale=0.75, rescan_full=True, rescan_min_score=0.8)
    assert TrackSearch(scored, options).scan_stands(answer(0.9))
    assert not TrackSearch(scored, options).scan_stands(answer(0.6))
    assert TrackSearch(scored, dataclasses.replace(options, rescan_min_score=0.0)).scan_stands(answer(0.6))
    assert TrackSearch(synthetic_model, options).scan_stands(answer(float("nan")))
    assert not TrackSearch(scored, options).scan_stands(dataclasses.replace(answer(0.9), faces=()))
    with pytest.raises(ValueError):
        TrackerOptions(rescan_min_score=1.5)
