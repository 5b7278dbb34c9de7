import io

import cv2
import numpy as np
import pytest
from PIL import Image

from service.engine.decode import DecodeError, ImageLimits, decode_image


def decode_gray(data, k):
    """The decoder at reduction ``k``, as the eye reads it."""
    return decode_image(data, ImageLimits(), reduction=k).reduced


def _jpeg(w, h, orientation=None):
    rng = np.random.default_rng(0)
    rgb = cv2.resize(rng.integers(0, 255, (h // 8, w // 8, 3), np.uint8), (w, h))
    im = Image.fromarray(rgb)
    buf = io.BytesIO()
    if orientation is None:
        im.save(buf, "JPEG", quality=90)
    else:
        exif = Image.Exif()
        exif[0x0112] = orientation
        im.save(buf, "JPEG", quality=90, exif=exif.tobytes())
    return buf.getvalue()


@pytest.mark.parametrize("k", [1, 2, 4, 8])
def test_reduced_decode_keeps_the_full_size_and_the_content(k):
    data = _jpeg(1000, 600)
    full = decode_gray(data, 1)
    red = decode_gray(data, k)
    assert (red.width, red.height) == (1000, 600)
    assert red.pixels.shape == (-(-600 // k), -(-1000 // k))
    # the DCT-scaled decode is the full image, smaller: compare at the reduced size
    ref = cv2.resize(full.pixels, red.pixels.shape[::-1], interpolation=cv2.INTER_AREA)
    assert np.abs(ref.astype(int) - red.pixels).mean() < 3


def test_the_full_size_follows_exif_orientation():
    assert decode_gray(_jpeg(640, 480), 1).width == 640
    data = _jpeg(640, 480, orientation=6)  # rotated 90 degrees: shown as 480 x 640
    assert (decode_gray(data, 1).width, decode_gray(data, 1).height) == (480, 640)
    red = decode_gray(data, 2)
    assert (red.width, red.height) == (480, 640)
    assert red.pixels.shape == (320, 240)


def test_bad_bytes_are_a_decode_error():
    with pytest.raises(DecodeError):
        decode_gray(b"not an image", 2)
    with pytest.raises(ValueError):
        decode_gray(_jpeg(64, 64), 3)
