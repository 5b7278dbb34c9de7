"""service.engine.decode on its own: modes, bit depths, transparency, frames, broken EXIF."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from PIL import Image

from service.engine.decode import DecodeError
from service.engine.decode import ImageLimits, decode_image

from tests.api.helpers import encode

LIMITS = ImageLimits()


def test_48_bit_png_matches_its_8_bit_reduction():
    a = np.random.default_rng(0).integers(0, 65536, (40, 50, 3)).astype(np.uint16)
    ok, buf = cv2.imencode(".png", a)
    d = decode_image(buf.tobytes(), LIMITS)
    expected = cv2.cvtColor((a >> 8).astype(np.uint8), cv2.COLOR_BGR2GRAY)
    assert d.gray.shape == (40, 50)
    assert np.abs(d.gray.astype(int) - expected).max() <= 1


def test_16_bit_tiff_full_scale_is_white():
    ok, buf = cv2.imencode(".tiff", np.full((40, 50), 65535, np.uint16))
    d = decode_image(buf.tobytes(), LIMITS)
    assert d.mode.startswith("I;16") and d.gray.min() == 255


@pytest.mark.parametrize("values", [np.linspace(0, 1, 2000), np.linspace(-5, 300, 2000)])
def test_float_images_are_scaled_to_the_full_range(values):
    im = Image.fromarray(values.astype(np.float32).reshape(40, 50))
    d = decode_image(encode(im, "TIFF"), LIMITS)
    assert d.mode == "F" and (d.gray.min(), d.gray.max()) == (0, 255)


def test_32_bit_integer_images_are_scaled():
    im = Image.fromarray(np.arange(2000, dtype=np.int32).reshape(40, 50) * 1000)
    d = decode_image(encode(im, "TIFF"), LIMITS)
    assert d.mode == "I" and (d.gray.min(), d.gray.max()) == (0, 255)


def test_transparency_is_composited_over_white():
    rgba = Image.new("RGBA", (40, 40), (0, 0, 0, 0))
    assert decode_image(encode(rgba), LIMITS).gray.min() == 255
    pal = Image.new("P", (40, 40), 0)
    pal.putpalette([0, 0, 0] * 256)
    assert decode_image(encode(pal, "PNG", transparency=0), LIMITS).gray.min() == 255
    half = Image.new("RGBA", (40, 40), (0, 0, 0, 128))
    assert 120 <= decode_image(encode(half), LIMITS).gray[0, 0] <= 135


def test_animated_webp_uses_the_first_frame():
    frames = [Image.new("RGB", (40, 40), c) for c in ("white", "black")]
    d = decode_image(encode(frames[0], "WEBP", save_all=True, append_images=frames[1:], lossless=True), LIMITS)
    assert d.frames == 2 and d.gray.min() == 255


def test_broken_exif_is_ignored():
    d = decode_image(encode(Image.new("RGB", (40, 30)), "JPEG", exif=b"Exif\x00\x00garbage!!"), LIMITS)
    assert d.orientation == 1 and (d.width, d.height) == (40, 30)


def test_keep_color_returns_rgb_in_the_oriented_frame():
    im = Image.new("RGB", (60, 30), (255, 0, 0))
    exif = im.getexif()
    exif[0x0112] = 8
    d = decode_image(encode(im, "PNG", exif=exif.tobytes()), LIMITS, keep_color=True)
    assert d.rgb.shape == (60, 30, 3) and d.gray.shape == (60, 30)
    assert tuple(d.rgb[0, 0]) == (255, 0, 0)
    assert decode_image(encode(im), LIMITS).rgb is None


def test_formats_are_an_allowlist():
    png = encode(Image.new("L", (40, 40)))
    with pytest.raises(DecodeError) as e:
        decode_image(png, ImageLimits(formats=("JPEG",)))
    assert e.value.code == "unsupported_media_type" and "PNG images are not accepted" in e.value.message
