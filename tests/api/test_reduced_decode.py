"""Decoding less: a JPEG is decoded at the reduction the model's fovea plan allows.

The decoder (``decode_image(..., reduction=k or f(w, h))``) on its own -- odd sizes, EXIF,
gray/CMYK/MPO JPEGs, the limits still checked on the full-resolution header -- and the
route: ``method=mipomdp, fallback=none`` with a bounded-glimpse model decodes a 1080p
JPEG at 1/2 and still answers in full-resolution pixels; ``method=full``,
``fallback=full``, other formats and the paper-geometry model decode in full.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from PIL import Image

from service.engine.backend import Backend
from service.engine.decode import DecodeError
from service.engine.decode import ImageLimits, decode_image
from service.api.schemas import DetectResponse
from service.eye.detectors import DetectorSpec
from service.eye.haar import HaarSpec
from service.eye.fovea import FoveaOptions
from service.eye.model import untrained_model

from .helpers import encode

LIMITS = ImageLimits()
HD = (1920, 1080)


def _bounded(min_face_px: int = 48, detector: DetectorSpec = HaarSpec()):
    """A bounded-glimpse model. With the haar cascade's 20 px window a 48 px smallest face
    lets every glimpse be shrunk >= 2.4x, so 1/2 resolution is enough (min_face_px=24
    would need 1.2x: full resolution)."""
    fov = FoveaOptions(max_patch=(320, 240), min_face_px=min_face_px, count_cap=3,
                       confidence_bins=(0.2, 0.5, 0.8))
    return untrained_model(np.ones((2, 21, 21, fov.n_symbols)), fovea=fov, detector=detector,
                           name="bounded")


@pytest.fixture(scope="module")
def hd_rgb() -> Image.Image:
    """scikit-image's astronaut upscaled to 1920 x 1080 (a real photo, a real face)."""
    from skimage import data  # a declared test dependency: missing is an error, not a skip
    return Image.fromarray(data.astronaut()).resize(HD, Image.Resampling.BICUBIC)


@pytest.fixture(scope="module")
def hd_jpeg(hd_rgb: Image.Image) -> bytes:
    return encode(hd_rgb, "JPEG", quality=90)


@pytest.fixture
def bounded_client(make_client):
    return make_client(Backend(_bounded()))


def _rotated_jpeg(im: Image.Image, orientation: int = 6) -> bytes:
    exif = im.getexif()
    exif[0x0112] = orientation
    return encode(im, "JPEG", quality=90, exif=exif.tobytes())


def _post(client, data: bytes, ctype: str = "image/jpeg", path: str = "/v1/detect", **params):
    return client.post(path, params=params, files={"image": ("upload", data, ctype)})


# --------------------------------------------------------------------------- the decoder


@pytest.mark.parametrize("k", [2, 4, 8])
@pytest.mark.parametrize("size", [(640, 480), (1921, 1081), (203, 117)])
def test_jpeg_is_decoded_at_the_asked_reduction_for_any_size(k, size):
    """Pillow picks its scale by integer division: asked for ceil(w / k), a side not a
    multiple of k would come out in full. The decoder gets exactly 1/k, sized ceil(w / k)."""
    w, h = size
    rgb = np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)
    d = decode_image(encode(Image.fromarray(rgb), "JPEG", quality=95), LIMITS, reduction=k)
    assert d.reduction == k
    assert (d.width, d.height) == (w, h)
    assert d.gray.shape == (-(-h // k), -(-w // k)) and d.gray.flags.c_contiguous
    r = d.reduced
    assert (r.reduction, r.width, r.height) == (k, w, h) and r.pixels is d.gray


def test_reduced_pixels_are_the_full_decode_shrunk():
    smooth = cv2.GaussianBlur(np.random.default_rng(1).integers(0, 256, (480, 640), dtype=np.uint8), (0, 0), 6)
    data = encode(Image.fromarray(smooth), "JPEG", quality=95)
    full = decode_image(data, LIMITS).gray
    half = decode_image(data, LIMITS, reduction=2).gray
    area = cv2.resize(full, (320, 240), interpolation=cv2.INTER_AREA)
    assert np.abs(half.astype(int) - area).mean() < 2.0


def test_reduction_one_is_the_full_decode(hd_jpeg):
    a, b = decode_image(hd_jpeg, LIMITS), decode_image(hd_jpeg, LIMITS, reduction=1)
    assert a.reduction == b.reduction == 1 and np.array_equal(a.gray, b.gray)
    assert a.gray.shape == (1080, 1920)


@pytest.mark.parametrize("fmt", ["PNG", "WEBP", "TIFF", "BMP"])
def test_other_formats_are_decoded_in_full(fmt):
    """Decision: only JPEG decoders can skip work, so only JPEG is decoded reduced; the
    reduction function is not even asked for the others."""
    asked = []

    def reduction(w, h):
        asked.append((w, h))
        return 2

    kw = {"lossless": True} if fmt == "WEBP" else {}
    d = decode_image(encode(Image.new("RGB", (300, 200), "gray"), fmt, **kw), LIMITS, reduction=reduction)
    assert d.reduction == 1 and d.gray.shape == (200, 300) and (d.width, d.height) == (300, 200)
    assert asked == []
    assert decode_image(encode(Image.new("L", (300, 200)), fmt, **kw), LIMITS, reduction=4).reduction == 1


def test_the_reduction_is_asked_for_the_oriented_size_and_the_size_stays_full():
    asked = []

    def reduction(w, h):
        asked.append((w, h))
        return 4

    im = Image.new("RGB", (400, 200), "white")
    im.paste((0, 0, 0), (0, 0, 100, 100))  # a dark top-left square
    d = decode_image(_rotated_jpeg(im, 6), LIMITS, reduction=reduction)
    assert asked == [(200, 400)]  # what a browser shows, asked before decoding
    assert (d.width, d.height, d.orientation, d.reduction) == (200, 400, 6, 4)
    assert d.gray.shape == (100, 50)
    assert d.gray[:20, -20:].mean() < 40 and d.gray[-20:, :20].mean() > 200  # rotated clockwise


def test_an_unusable_orientation_asks_again_for_the_size_it_kept(monkeypatch):
    """If the EXIF rotation cannot be applied after all, the size differs from the one the
    reduction was chosen for: it is asked again and the image re-decoded if need be."""
    import service.engine.decode as imaging

    def broken(im):
        raise ValueError("broken EXIF")

    monkeypatch.setattr(imaging.ImageOps, "exif_transpose", broken)
    asked = []

    def reduction(w, h):
        asked.append((w, h))
        return 2 if h > w else 1  # only the portrait (rotated) size may be reduced

    d = decode_image(_rotated_jpeg(Image.new("RGB", (400, 200)), 6), LIMITS, reduction=reduction)
    assert asked == [(200, 400), (400, 200)]
    assert (d.width, d.height, d.orientation, d.reduction) == (400, 200, 1, 1)
    assert d.gray.shape == (200, 400)


def test_limits_are_checked_on_the_full_header_before_the_reduction_is_asked():
    asked = []

    def reduction(w, h):
        asked.append((w, h))
        return 8

    data = encode(Image.new("RGB", (400, 300)), "JPEG")
    with pytest.raises(DecodeError) as e:
        decode_image(data, ImageLimits(max_pixels=400 * 300 - 1), reduction=reduction)
    assert e.value.code == "image_too_large"
    with pytest.raises(DecodeError) as e:
        decode_image(encode(Image.new("RGB", (400, 20)), "JPEG"), LIMITS, reduction=reduction)
    assert e.value.code == "image_too_small"
    assert asked == []
    # the minimum is the full-resolution side: 40 px at 1/8 (5 px) is a 40 px image
    d = decode_image(encode(Image.new("RGB", (40, 40)), "JPEG"), LIMITS, reduction=reduction)
    assert (d.width, d.height, d.reduction, d.gray.shape) == (40, 40, 8, (5, 5))


@pytest.mark.parametrize("mode", ["L", "CMYK"])
def test_gray_and_cmyk_jpegs_are_reduced(mode):
    im = Image.new(mode, (330, 250), 200 if mode == "L" else (0, 0, 0, 55))
    d = decode_image(encode(im, "JPEG"), LIMITS, reduction=2)
    assert d.mode == mode and d.reduction == 2 and d.gray.shape == (125, 165)
    assert abs(int(d.gray.mean()) - 200) <= 3


def test_mpo_first_image_is_reduced():
    frames = [Image.new("RGB", (320, 240), c) for c in ("white", "black")]
    data = encode(frames[0], "MPO", save_all=True, append_images=frames[1:])
    d = decode_image(data, LIMITS, reduction=2)
    assert d.format == "MPO" and d.frames == 2
    assert d.reduction == 2 and d.gray.shape == (120, 160) and d.gray.min() > 240


def test_keep_color_is_reduced_too():
    d = decode_image(encode(Image.new("RGB", (100, 60), (255, 0, 0)), "JPEG"), LIMITS, keep_color=True, reduction=2)
    assert d.reduction == 2 and d.rgb.shape == (30, 50, 3) and d.gray.shape == (30, 50)
    assert d.rgb[15, 25, 0] > 200


def test_a_reduction_jpeg_cannot_use_is_refused():
    with pytest.raises(ValueError, match="reduction"):
        decode_image(encode(Image.new("RGB", (64, 64)), "JPEG"), LIMITS, reduction=3)


# --------------------------------------------------------------------------- the engine


def test_the_engine_asks_the_models_plan():
    from service.engine.backend import SearchRequest
    from service.eye.results import SearchOptions

    bounded = Backend(_bounded())
    assert bounded.reduction(*HD) == bounded.model.plan(*HD, (20, 20)).reduction == 2
    # the brief's 24 px smallest face needs full resolution with a 20 px window ...
    assert Backend(_bounded(24)).reduction(*HD) == 1
    # ... and 1/2 with the CNN's 10 px window
    assert Backend(_bounded(24)).plan(*HD, (10, 10)).reduction == 2
    assert Backend(untrained_model()).reduction(4000, 3000) == 1
    # what needs every pixel is decoded in full
    assert bounded.reduction(*HD, SearchRequest("full")) == 1
    assert bounded.reduction(*HD, SearchRequest(options=SearchOptions(fallback="full"))) == 1


# --------------------------------------------------------------------------- the route


def test_bounded_model_decodes_1080p_at_half_and_answers_in_full_pixels(bounded_client, hd_jpeg):
    r = _post(bounded_client, hd_jpeg)
    assert r.status_code == 200, r.text
    body = r.json()
    DetectResponse.model_validate(body)
    assert body["decode_reduction"] == 2
    assert body["image"] == {"width": 1920, "height": 1080, "format": "JPEG", "frames": 1, "orientation": 1}
    assert body["n_fixations"] >= 1
    right = bottom = 0
    for f in body["fixations"]:
        for p in f["patches"]:
            assert p["x"] >= 0 and p["y"] >= 0 and p["x"] + p["w"] <= 1920 and p["y"] + p["h"] <= 1080
            right, bottom = max(right, p["x"] + p["w"]), max(bottom, p["y"] + p["h"])
    assert (right, bottom) == HD  # the largest patch is the whole full-resolution image
    for face in body["faces"]:
        b = face["box"]
        assert 0 <= b["x"] and b["x"] + b["w"] <= 1920 and 0 <= b["y"] and b["y"] + b["h"] <= 1080


def test_the_route_searches_the_reduced_decode(bounded_client, hd_jpeg):
    """The answer is the engine's search of the 1/2 decode, in full-resolution pixels."""
    from service.eye.results import SearchOptions
    from service.eye.search import search

    params = {"policy": "random", "seed": 0, "confidence": 1.0, "max_fixations": 12}
    body = _post(bounded_client, hd_jpeg, **params).json()
    assert body["decode_reduction"] == 2 and body["n_fixations"] == 12
    model, options = _bounded(), SearchOptions(**params)
    detector = model.detector.build()
    half = search(decode_image(hd_jpeg, LIMITS, reduction=2).reduced, model, detector, options)
    assert half.image_size == HD
    got = [(f["cell"]["col"], f["cell"]["row"], f["detections"]) for f in body["fixations"]]
    assert got == [(*f.cell, f.detections) for f in half.fixations]
    assert body["detector_pixels"] == half.detector_pixels


@pytest.mark.parametrize("params", [{"method": "full"}, {"fallback": "full"}])
def test_full_scan_and_fallback_decode_in_full(bounded_client, hd_jpeg, params):
    r = _post(bounded_client, hd_jpeg, **params)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["decode_reduction"] == 1
    assert (body["image"]["width"], body["image"]["height"]) == HD


def test_visualize_decodes_in_full(bounded_client, hd_jpeg):
    r = _post(bounded_client, hd_jpeg, path="/v1/detect/visualize")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png"


def test_exif_rotated_jpeg_reports_the_rotated_full_size(bounded_client, hd_rgb):
    body = _post(bounded_client, _rotated_jpeg(hd_rgb, 6)).json()
    assert body["decode_reduction"] == 2
    assert body["image"] | {} == {"width": 1080, "height": 1920, "format": "JPEG", "frames": 1, "orientation": 6}
    for f in body["fixations"]:
        for p in f["patches"]:
            assert p["x"] + p["w"] <= 1080 and p["y"] + p["h"] <= 1920


def test_png_is_decoded_in_full(bounded_client, hd_rgb):
    body = _post(bounded_client, encode(hd_rgb.resize((960, 540)), "PNG"), "image/png").json()
    assert body["decode_reduction"] == 1 and (body["image"]["width"], body["image"]["height"]) == (960, 540)


def test_paper_geometry_always_decodes_in_full(client, hd_jpeg, grace_hopper_jpeg):
    for data in (hd_jpeg, grace_hopper_jpeg):
        body = _post(client, data, max_fixations=3).json()
        assert body["decode_reduction"] == 1, body


def test_an_injected_engine_without_a_plan_decodes_in_full(make_client, fake, hd_jpeg):
    body = _post(make_client(fake.backends()), hd_jpeg).json()
    assert body["decode_reduction"] == 1 and body["image"]["width"] == 1920


def test_openapi_documents_decode_reduction(client):
    props = client.get("/openapi.json").json()["components"]["schemas"]["DetectResponse"]["properties"]
    assert props["decode_reduction"]["type"] == "integer" and props["decode_reduction"]["default"] == 1
    assert "decode_reduction" in props and props["decode_reduction"]["description"]


def test_cnn_bounded_model_decodes_at_half(make_client, real_backend, hd_jpeg):
    """The real CNN (10 px window): a 24 px smallest face already allows 1/2 at 1080p."""
    from service.eye.cnn import CnnSpec

    problem = CnnSpec.unavailable()
    if problem:
        pytest.skip(problem)
    cnn = Backend(_bounded(24, CnnSpec()))
    c = make_client({"haar": real_backend, "cnn": cnn})
    body = _post(c, hd_jpeg, detector="cnn").json()
    assert body["model"]["detector"] == "cnn" and body["decode_reduction"] == 2
    assert (body["image"]["width"], body["image"]["height"]) == HD
