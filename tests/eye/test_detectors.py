import numpy as np
import pytest

from service.eye.detectors import (
    DetectorSpec,
    HaarCascade,
    ImageError,
    PerThreadDetector,
    available_detectors,
    register_detector,
)


def test_haar_is_registered_and_raw():
    assert "haar" in available_detectors()
    det = DetectorSpec().build()
    assert isinstance(det, HaarCascade)
    assert det.window == (20, 20)
    assert det.spec.min_neighbors == 0 and det.spec.scale_factor == 1.1


def test_raw_detections_on_a_real_face(astronaut_gray):
    boxes = DetectorSpec().build().detect(astronaut_gray)
    assert boxes.dtype == np.int32 and boxes.shape[1] == 4
    assert len(boxes) >= 3  # raw, ungrouped: several boxes on one face
    # the astronaut's face is around x 160-250, y 60-160 of the 512x512 image
    cx = boxes[:, 0] + boxes[:, 2] / 2
    cy = boxes[:, 1] + boxes[:, 3] / 2
    assert ((cx > 150) & (cx < 260) & (cy > 50) & (cy < 170)).mean() > 0.5


def test_max_size_limits_boxes(astronaut_gray):
    det = DetectorSpec().build()
    boxes = det.detect(astronaut_gray, max_size=60)
    assert (boxes[:, 2] <= 60).all()


def test_tiny_and_bad_images_never_reach_opencv():
    det = DetectorSpec().build()
    assert det.detect(np.zeros((5, 5), np.uint8)).shape == (0, 4)
    with pytest.raises(ImageError):
        det.detect(np.zeros((50, 50), np.float64))
    with pytest.raises(ImageError):
        det.detect(np.zeros((50, 50, 3), np.uint8))
    with pytest.raises(ImageError):
        det.detect(np.zeros((0, 10), np.uint8), min_size=0)


def test_unknown_backend_and_cascade():
    with pytest.raises(ValueError):
        DetectorSpec(name="nope").build()
    with pytest.raises(FileNotFoundError):
        DetectorSpec(cascade="no_such_cascade.xml").build()


def test_a_second_backend_plugs_in_without_search_changes(bright_square):
    from service.eye.model import untrained_model
    from service.eye.search import search

    class Bright:
        window = (20, 20)

        def __init__(self, spec):
            self.spec = spec

        def detect(self, gray, min_size=0, max_size=0):
            ys, xs = np.nonzero(gray > 200)
            if not len(xs):
                return np.zeros((0, 4), np.int32)
            return np.array([[xs.min(), ys.min(), np.ptp(xs) + 1, np.ptp(ys) + 1]] * 3, np.int32)

    register_detector("bright-test", Bright)
    det = DetectorSpec(name="bright-test").build()
    from tests.eye.conftest import synthetic_tables

    res = search(bright_square, untrained_model(synthetic_tables()), det)
    assert res.faces and res.faces[0].cell == (5, 16)


def test_per_thread_detectors_are_distinct():
    import threading

    pool = PerThreadDetector(DetectorSpec())
    seen = []
    t = threading.Thread(target=lambda: seen.append(pool.get()))
    t.start()
    t.join()
    assert pool.get() is pool.get()
    assert seen[0] is not pool.get()


def test_describe_has_cascade_hash():
    d = DetectorSpec().describe()
    assert len(d["cascade_sha256"]) == 64


def test_cnn_backend_finds_the_astronaut(astronaut_gray):
    pytest.importorskip("yuface", reason="the CNN backend is the optional extra .[cnn]")
    det = DetectorSpec(name="cnn").build()
    boxes = det.detect(astronaut_gray)
    assert len(boxes) >= 1
    cx, cy = boxes[0, 0] + boxes[0, 2] / 2, boxes[0, 1] + boxes[0, 3] / 2
    assert 150 < cx < 260 and 50 < cy < 170
    assert len(det.detect(astronaut_gray, max_size=40)) == 0  # the face is ~100 px
