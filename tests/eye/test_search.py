import dataclasses

import numpy as np
import pytest

from service.eye.baseline import full_scan
from service.eye.detectors import ImageError
from service.eye.results import SearchOptions
from service.eye.search import search
from tests.eye.conftest import FaceAt
from tests.fakes import BoxDetector


def test_search_finds_the_bright_square(bright_square_image, synthetic_model, fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector, SearchOptions())
    assert res.method == "mipomdp"
    assert res.map_cell == (5, 16)
    assert len(res.faces) == 1
    f = res.faces[0]
    assert f.cell == (5, 16)
    assert abs(f.box.x - 42) <= 2 and abs(f.box.w - 20) <= 2
    assert res.no_face_probability < 0.1
    assert res.n_fixations == len(res.fixations) >= 1
    # the trace is consistent: monotone time, patches inside the image
    ms = [fx.ms for fx in res.fixations]
    assert ms == sorted(ms)
    for fx in res.fixations:
        for p in fx.patches:
            assert p.rect.x >= 0 and p.rect.x + p.rect.w <= 210


def test_no_face_image_yields_no_face(synthetic_model, fake_detector):
    res = search(np.zeros((210, 210), np.uint8), synthetic_model, fake_detector, SearchOptions())
    assert res.faces == ()
    assert res.no_face_probability > 0.5


def test_stop_on_first_repeat(bright_square_image, synthetic_model, fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector, SearchOptions(policy="map", max_fixations=50))
    cells = [fx.cell for fx in res.fixations]
    assert len(cells) == len(set(cells))  # stopped before repeating
    assert res.n_fixations < 50


def test_max_fixations_stop(bright_square_image, synthetic_model, fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector,
                 SearchOptions(policy="random", seed=1, stop_on_repeat=False, max_fixations=4))
    assert res.n_fixations == 4


def test_confidence_stop(bright_square_image, synthetic_model, fake_detector):
    loose = search(bright_square_image, synthetic_model, fake_detector,
                   SearchOptions(policy="random", seed=3, stop_on_repeat=False, max_fixations=30, confidence=0.5))
    assert loose.fixations[-1].max_probability >= 0.5
    assert all(fx.max_probability < 0.5 for fx in loose.fixations[:-1])


def test_deadline_stop(bright_square_image, synthetic_model, fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector,
                 SearchOptions(policy="random", seed=0, stop_on_repeat=False, max_fixations=400, deadline_ms=1e-6))
    assert res.n_fixations == 1


def test_random_policy_is_seeded(bright_square_image, synthetic_model, fake_detector):
    o = SearchOptions(policy="random", seed=7, stop_on_repeat=False, max_fixations=6)
    a = search(bright_square_image, synthetic_model, fake_detector, o)
    b = search(bright_square_image, synthetic_model, fake_detector, o)
    assert [f.cell for f in a.fixations] == [f.cell for f in b.fixations]


def test_center_policy_fixates_centre_once(bright_square_image, synthetic_model, fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector, SearchOptions(policy="center"))
    assert [f.cell for f in res.fixations] == [(10, 10)]


def test_max_faces_finds_two(synthetic_model, fake_detector):
    img = np.zeros((210, 210), np.uint8)
    img[20:40, 20:40] = 255
    img[150:170, 150:170] = 255

    class Blobs(BoxDetector):
        def boxes(self, gray, min_size=0, max_size=0):
            import cv2
            n, _, stats, _ = cv2.connectedComponentsWithStats((gray > 200).astype(np.uint8))
            out = [s[:4] for s in stats[1:]]
            return np.array([b for b in out for _ in range(3)], np.int32).reshape(-1, 4)

    res = search(img, synthetic_model, Blobs(), SearchOptions(policy="map", max_faces=3, max_fixations=40))
    cells = sorted(f.cell for f in res.faces)
    assert cells == [(3, 3), (16, 16)]  # centres (30, 30) and (160, 160)
    one = search(img, synthetic_model, Blobs(), SearchOptions(policy="map", max_faces=1, max_fixations=40))
    assert len(one.faces) == 1


def test_full_scan_baseline(bright_square_image, synthetic_model, fake_detector):
    res = full_scan(bright_square_image, synthetic_model, fake_detector)
    assert res.method == "full" and res.map_cell == (5, 16) and len(res.faces) == 1
    empty = full_scan(np.zeros((210, 210), np.uint8), synthetic_model, fake_detector)
    assert empty.faces == () and empty.no_face_probability == 1.0


def test_a_face_the_eye_believes_in_weakly_falls_back_with_fallback_probability(bright_square_image, synthetic_model,
                                                                                 fake_detector):
    """The eye's face here has p 0.966: ``fallback_probability`` 0.97 scans (the scan's face
    stands), 0.5 and the default 0 keep the eye's face; out of [0, 1] is refused."""
    kept = search(bright_square_image, synthetic_model, fake_detector, SearchOptions(fallback="full"))
    assert not kept.fallback and kept.faces[0].probability == pytest.approx(0.966, abs=1e-3)
    low = search(bright_square_image, synthetic_model, fake_detector, SearchOptions(fallback="full", fallback_probability=0.5))
    assert not low.fallback
    scanned = search(bright_square_image, synthetic_model, fake_detector,
                     SearchOptions(fallback="full", fallback_probability=0.97))
    assert scanned.fallback and scanned.faces[0].cell == (5, 16) and np.isnan(scanned.faces[0].raw_probability)
    with pytest.raises(ValueError):
        SearchOptions(fallback_probability=1.5)


def test_a_search_that_falls_back_on_a_weak_face_records_the_eyes_faces(bright_square_image, synthetic_model,
                                                                        fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector, SearchOptions(fallback="full", fallback_probability=0.97))
    assert res.fallback and [f.cell for f in res.eye_faces] == [(5, 16)]
    empty = search(np.zeros((210, 210), np.uint8), synthetic_model, fake_detector, SearchOptions(fallback="full"))
    assert empty.fallback and empty.eye_faces == ()


class ShapesSeen(FaceAt):
    """The bright-square detector, recording the shape of every image it is given."""

    def __init__(self):
        self.shapes = []

    def boxes(self, gray, min_size=0, max_size=0):
        self.shapes.append(gray.shape)
        return super().boxes(gray)


def test_a_full_scan_at_a_scale_sees_a_smaller_image_and_answers_in_its_pixels(bright_square_image, synthetic_model):
    """``scale=0.5``: the detector gets the 105 x 105 image, the face's box comes back in
    the 210 x 210 image's pixels (the 20 px square at (42, 152), cell (5, 16)), and the
    detector's pixels are the scan's; a scale outside (0, 1] is refused."""

    det = ShapesSeen()
    half = full_scan(bright_square_image, synthetic_model, det, scale=0.5)
    assert det.shapes == [(105, 105)] and half.detector_pixels == 105 * 105
    assert half.faces[0].cell == (5, 16)
    b = half.faces[0].box
    assert (b.x, b.y, b.w, b.h) == (42, 152, 20, 20)
    whole = full_scan(bright_square_image, synthetic_model, det)
    assert det.shapes[-1] == (210, 210) and whole.detector_pixels == 210 * 210
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError):
            full_scan(bright_square_image, synthetic_model, det, scale=bad)


def test_the_eyes_fallback_scan_runs_at_fallback_scale(synthetic_model):
    """A search that finds nothing falls back to a scan of the image at ``fallback_scale``."""

    det = ShapesSeen()  # the black image: no boxes
    res = search(np.zeros((210, 210), np.uint8), synthetic_model, det, SearchOptions(fallback="full", fallback_scale=0.5))
    assert res.fallback and det.shapes[-1] == (105, 105)
    with pytest.raises(ValueError):
        SearchOptions(fallback_scale=0.0)


@pytest.mark.parametrize("bad", [
    np.zeros((10, 300), np.uint8),            # smaller than the grid
    np.zeros((100, 100), np.float32),         # wrong dtype
    np.zeros((100, 100, 3), np.uint8),        # colour
    np.zeros((0, 0), np.uint8),               # empty
    "not an array",
])
def test_bad_images_raise_clear_errors(bad, synthetic_model, fake_detector):
    with pytest.raises(ImageError):
        search(bad, synthetic_model, fake_detector)
    with pytest.raises(ImageError):
        full_scan(bad, synthetic_model, fake_detector)


def test_options_validate():
    with pytest.raises(ValueError):
        SearchOptions(policy="nope")
    with pytest.raises(ValueError):
        SearchOptions(confidence=1.5)
    with pytest.raises(ValueError):
        dataclasses.replace(SearchOptions(), max_fixations=0)


def test_inhibition_of_return_never_repeats(bright_square_image, synthetic_model, fake_detector):
    res = search(bright_square_image, synthetic_model, fake_detector,
                 SearchOptions(policy="map", inhibit_return=True, stop_on_repeat=False, max_fixations=12))
    cells = [fx.cell for fx in res.fixations]
    assert len(cells) == 12 and len(set(cells)) == 12


def test_fallback_scans_the_whole_image_when_the_eye_finds_nothing(synthetic_model):
    class OnlyBigImages(BoxDetector):
        """Sees the square only in an image larger than any patch: the full scan."""

        def boxes(self, gray, min_size=0, max_size=0):
            if gray.shape[0] < 200:
                return np.zeros((0, 4), np.int32)
            return np.array([[42, 152, 20, 20]] * 4, np.int32)

    img = np.zeros((210, 210), np.uint8)
    plain = search(img, synthetic_model, OnlyBigImages(), SearchOptions(max_fixations=3))
    assert plain.faces == () and not plain.fallback
    fb = search(img, synthetic_model, OnlyBigImages(), SearchOptions(max_fixations=3, fallback="full"))
    assert fb.fallback and fb.method == "mipomdp"
    assert len(fb.faces) == 1 and fb.faces[0].cell == (5, 16) and fb.map_cell == (5, 16)
    assert fb.n_fixations == plain.n_fixations and fb.detector_pixels > plain.detector_pixels
    with pytest.raises(ValueError):
        SearchOptions(fallback="sometimes")


def test_an_eye_face_carries_its_cells_best_box_score(bright_square_image, synthetic_model, fake_detector):
    """The cascade-like fake scores every box 1; a scored one gives its best box in the face's cell."""
    res = search(bright_square_image, synthetic_model, fake_detector, SearchOptions())
    assert res.faces[0].score == 1.0

    class Scored(FaceAt):
        def detect_scored(self, gray, min_size=0, max_size=0):
            b = self.boxes(gray)
            return b, np.array([0.3, 0.6, 0.45])[: len(b)]

    res = search(bright_square_image, synthetic_model, Scored(), SearchOptions())
    assert res.faces[0].cell == (5, 16) and res.faces[0].score == pytest.approx(0.6)


def test_a_face_on_weak_boxes_only_falls_back_with_fallback_score(bright_square_image, synthetic_model):
    """The eye's face rests on boxes scoring 0.3 at most: ``fallback_score=0.5`` scans the
    image (whose box here scores 0.9), 0.25 or the default 0 keep the eye's answer."""

    class WeakInPatches(FaceAt):
        def detect_scored(self, gray, min_size=0, max_size=0):
            b = self.boxes(gray)
            whole = gray.shape[0] >= 200  # only the full scan sees the whole image at full size
            return b, np.full(len(b), 0.9 if whole else 0.3)

    det = WeakInPatches()
    kept = search(bright_square_image, synthetic_model, det, SearchOptions(fallback="full"))
    assert not kept.fallback and kept.faces[0].score == pytest.approx(0.3)
    low = search(bright_square_image, synthetic_model, det, SearchOptions(fallback="full", fallback_score=0.25))
    assert not low.fallback
    scanned = search(bright_square_image, synthetic_model, det, SearchOptions(fallback="full", fallback_score=0.5))
    assert scanned.fallback and scanned.faces[0].cell == (5, 16) and scanned.faces[0].score == pytest.approx(0.9)
    assert scanned.detector_pixels > kept.detector_pixels
    no_fallback = search(bright_square_image, synthetic_model, det, SearchOptions(fallback_score=0.5))
    assert not no_fallback.fallback  # the score only matters with fallback="full"
    with pytest.raises(ValueError):
        SearchOptions(fallback_score=1.5)


class ShrinkBiased:
    """Finds the bright square exactly at native resolution but 5 px (of its own input)
    too far right when the input is a shrunk patch -- as a CNN's box moves with resolution."""

    window = (10, 10)
    min_votes = 1

    def __init__(self, native_width):
        self.native_width = native_width

    def detect_scored(self, gray, min_size=0, max_size=0):
        ys, xs = np.nonzero(gray > 200)
        if len(xs) < 4:
            return np.zeros((0, 4), np.int32), np.zeros(0)
        x0, y0 = xs.min(), ys.min()
        w, h = xs.max() - x0 + 1, ys.max() - y0 + 1
        shrunk = gray.shape[1] < 0.9 * self.native_width and gray.shape[1] > 200
        return np.array([[x0 + (5 if shrunk else 0), y0, w, h]], np.int32), np.array([0.9])


def test_foveal_refinement_answers_with_the_sharp_look():
    from service.eye.fovea import FoveaOptions
    from service.eye.model import untrained_model

    img = np.zeros((900, 1600), np.uint8)
    img[400:500, 700:800] = 255  # a 100 px "face", centre (750, 450)
    results = {}
    fov = FoveaOptions(count_cap=3, confidence_bins=(0.2, 0.5, 0.8), max_patch=(800, 600), min_face_px=24)
    t = np.ones((2, 21, 21, fov.n_symbols))
    t[0, :, :, 0], t[1, :, :, 1:], t[1, :, :, 0] = 1e6, 200.0, 10.0  # one box is strong evidence
    model = untrained_model(t, fovea=fov)
    for refine in (False, True):
        results[refine] = search(img, model, ShrinkBiased(1600), SearchOptions(refine=refine))
    coarse, sharp = results[False].faces[0].box, results[True].faces[0].box
    assert abs(coarse.x - 700) >= 10  # 5 px of a 2.4x-shrunk glimpse: 12 px off
    assert abs(sharp.x - 700) <= 2 and abs(sharp.y - 400) <= 2
    assert results[True].detector_pixels > results[False].detector_pixels  # the extra look is counted


def test_faces_come_most_probable_first(synthetic_model):
    """A weak face found in the first round comes after a stronger one found in a later
    round (with this seed the rounds find the 3-box blob first): the answer is sorted by
    probability, not by the order of the rounds."""
    img = np.zeros((210, 210), np.uint8)
    img[95:115, 95:115] = 255  # centre: fixated first, 3 boxes
    img[150:170, 150:170] = 254  # off-centre: 9 boxes

    class TwoBlobs(BoxDetector):
        def boxes(self, gray, min_size=0, max_size=0):
            import cv2
            _, _, stats, _ = cv2.connectedComponentsWithStats((gray > 200).astype(np.uint8))
            out = []
            for x, y, w, h, _area in stats[1:]:
                bright = gray[y + h // 2, x + w // 2] == 255
                out += [(x, y, w, h)] * (3 if bright else 9)
            return np.array(out, np.int32).reshape(-1, 4)

    opts = SearchOptions(policy="random", seed=0, stop_on_repeat=False, max_faces=3, max_fixations=6)
    res = search(img, synthetic_model, TwoBlobs(), opts)
    assert res.map_cell == (10, 10)  # the first round ended on the weak blob
    assert [f.cell for f in res.faces] == [(16, 16), (10, 10)]
    probs = [f.probability for f in res.faces]
    assert probs == sorted(probs, reverse=True)
