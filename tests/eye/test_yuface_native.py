"""libfacedetection's C function through ctypes gives yuface's rows, and runs on several threads."""

import threading

import cv2
import numpy as np
import pytest

pytest.importorskip("yuface", reason="the CNN backend is the optional extra .[cnn]")

from service.eye.cnn import CnnSpec, YuFaceCNN  # noqa: E402
from service.eye.yuface_native import COLUMNS, native_detect  # noqa: E402


def _photos() -> list[np.ndarray]:
    from matplotlib import cbook
    from skimage import data

    with cbook.get_sample_data("grace_hopper.jpg") as f:
        hopper = cv2.imdecode(np.frombuffer(f.read(), np.uint8), cv2.IMREAD_COLOR)
    astronaut = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2BGR)
    return [hopper, astronaut]


@pytest.fixture(scope="module")
def native():
    fn = native_detect()
    if fn is None:
        pytest.skip("this yuface wheel ships no libfacedetection.so with facedetect_cnn")
    return fn


def _sizes(img):
    h, w = img.shape[:2]
    return [(w, h), (w // 2, h // 2), (224, 125), (97, 61), (w * 2 // 3 | 1, h * 2 // 3 | 1)]


def test_the_same_rows_as_yuface(native):
    compiled = __import__("yuface.yuface", fromlist=["detect"]).detect
    n_faces = 0
    for img in _photos():
        for size in _sizes(img):
            x = np.ascontiguousarray(cv2.resize(img, size, interpolation=cv2.INTER_AREA))
            ours, theirs = native(x), np.asarray(compiled(x))[:, :COLUMNS].astype(np.int32)
            assert ours.shape == theirs.shape and np.array_equal(ours, theirs), size
            n_faces += len(ours)
    assert n_faces >= 5  # the photos' faces were found, so rows were compared, not only empty answers


def test_threads_get_the_answers_of_one_thread(native):
    frames = [np.ascontiguousarray(cv2.resize(img, size)) for img in _photos() for size in _sizes(img)[:3]]
    expected = [native(f) for f in frames]
    got: dict[int, list] = {0: [], 1: []}

    def work(k):
        for _ in range(3):
            got[k].append([native(f) for f in frames])

    threads = [threading.Thread(target=work, args=(k,)) for k in got]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for runs in got.values():
        for run in runs:
            assert all(np.array_equal(a, b) for a, b in zip(run, expected))


def test_the_detector_uses_it_and_refuses_colour_it_cannot_take(native):
    det = YuFaceCNN(CnnSpec())
    assert det._detect is native
    with pytest.raises(ValueError, match="BGR"):
        native(np.zeros((40, 40), np.uint8))
    gray = cv2.cvtColor(_photos()[0], cv2.COLOR_BGR2GRAY)
    boxes, scores = det.detect_scored(gray)
    assert len(boxes) >= 1 and scores.max() > 0.5
