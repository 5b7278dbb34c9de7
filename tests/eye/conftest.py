import numpy as np
import pytest

from service.eye.model import untrained_model
from tests.fakes import BoxDetector


class FaceAt(BoxDetector):
    """A fake detector that 'sees' boxes at fixed image positions whenever they lie inside
    the (already cropped and shrunk) patch. It is told the patch geometry through
    ``set_patch`` by wrapping FovealView -- simpler: it detects bright squares."""

    def boxes(self, gray, min_size=0, max_size=0):
        ys, xs = np.nonzero(gray > 200)
        if len(xs) == 0:
            return np.zeros((0, 4), np.int32)
        x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
        w, h = x1 - x0 + 1, y1 - y0 + 1
        # several raw boxes, as a cascade gives
        return np.array([[x0, y0, w, h]] * 3, np.int32)


def synthetic_tables(n=21, cap=9):
    """Tables in which counts > 0 at a cell are strong evidence of a face there."""
    t = np.ones((2, n, n, cap + 1))
    t[0, :, :, 0] = 1000.0  # background: almost always 0
    t[1, :, :, 1:] = 200.0  # face: some boxes wherever it is seen
    t[1, :, :, 0] = 10.0
    return t


@pytest.fixture
def bright_square_image():
    img = np.zeros((210, 210), np.uint8)
    img[152:172, 42:62] = 255  # centre (52, 162) -> cell (5, 16)
    return img


@pytest.fixture
def synthetic_model():
    return untrained_model(synthetic_tables())


@pytest.fixture
def fake_detector():
    return FaceAt()


@pytest.fixture
def bright_square(bright_square_image):
    return bright_square_image


@pytest.fixture(scope="session")
def astronaut_gray():
    from skimage import data as skdata  # a declared test dependency: missing is an error, not a skip
    import cv2

    return cv2.cvtColor(skdata.astronaut(), cv2.COLOR_RGB2GRAY)


@pytest.fixture(scope="session")
def grace_hopper_gray():
    from matplotlib import cbook  # a declared test dependency: provides grace_hopper.jpg
    import cv2

    with cbook.get_sample_data("grace_hopper.jpg") as fh:
        data = np.frombuffer(fh.read(), np.uint8)
    return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
