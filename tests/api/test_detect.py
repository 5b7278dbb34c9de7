"""POST /v1/detect and /v1/detect/visualize: uploads, options, the response contract."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from service.api.schemas import DetectResponse

from .helpers import assert_error, encode, gray_image, square_image
from tests.serving import answer as _answer


def _upload(client, data: bytes, ctype: str = "image/jpeg", params: dict | None = None, form: dict | None = None):
    return client.post(
        "/v1/detect", params=params or {}, files={"image": ("upload", data, ctype)}, data=form or {}
    )


def test_multipart_jpeg_gives_the_documented_response(client, grace_hopper_jpeg):
    r = _upload(client, grace_hopper_jpeg, params={"max_fixations": 4})
    assert r.status_code == 200, r.text
    body = r.json()
    DetectResponse.model_validate(body)  # the response is the schema
    assert body["image"] == {"width": 512, "height": 600, "format": "JPEG", "frames": 1, "orientation": 1}
    assert body["method"] == "mipomdp"
    assert body["model"]["name"] == "untrained"
    assert 0.0 <= body["no_face_probability"] <= 1.0
    assert 1 <= body["n_fixations"] <= 4
    assert len(body["fixations"]) == body["n_fixations"]
    f0 = body["fixations"][0]
    assert f0["index"] == 0
    assert set(f0) == {"index", "cell", "center", "patches", "detections", "max_probability", "entropy", "ms"}
    assert set(f0["cell"]) == {"col", "row"} and set(f0["center"]) == {"x", "y"}
    for p in f0["patches"]:
        assert set(p) == {"x", "y", "w", "h", "cells"}
        assert 0 <= p["x"] and p["x"] + p["w"] <= 512 and 0 <= p["y"] and p["y"] + p["h"] <= 600
    for face in body["faces"]:
        b = face["box"]
        assert 0 <= b["x"] < 512 and 0 <= b["y"] < 600
    assert set(body["timings"]) == {"decode_ms", "search_ms", "total_ms"}
    assert body["timings"]["total_ms"] >= body["timings"]["search_ms"]
    timing = r.headers["server-timing"]
    assert "decode;dur=" in timing and "search;dur=" in timing


def test_raw_body_with_image_content_type(client, astronaut_png):
    r = client.post("/v1/detect", content=astronaut_png, headers={"content-type": "image/png"})
    assert r.status_code == 200, r.text
    assert r.json()["image"]["format"] == "PNG"


def test_raw_body_octet_stream_is_sniffed(client, astronaut_jpeg):
    r = client.post("/v1/detect", content=astronaut_jpeg, headers={"content-type": "application/octet-stream"})
    assert r.status_code == 200, r.text
    assert r.json()["image"]["format"] == "JPEG"


def test_declared_content_type_does_not_matter_only_the_bytes(client, astronaut_png):
    r = client.post("/v1/detect", content=astronaut_png, headers={"content-type": "image/jpeg"})
    assert r.status_code == 200 and r.json()["image"]["format"] == "PNG"


def test_options_as_form_fields_override_the_query(client, astronaut_jpeg):
    r = _upload(client, astronaut_jpeg, params={"method": "mipomdp", "trace": "true"},
                form={"method": "full", "max_faces": "2"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["method"] == "full" and body["fixations"] == []


def test_bad_form_field_is_a_validation_error(client, astronaut_jpeg):
    err = assert_error(_upload(client, astronaut_jpeg, form={"max_fixations": "zero"}), 422, "validation_error")
    assert err["details"][0]["loc"] == ["form", "max_fixations"]
    assert_error(_upload(client, astronaut_jpeg, form={"no_such_option": "1"}), 422, "validation_error")


def test_trace_false_drops_the_trace_but_counts_fixations(client, astronaut_jpeg):
    body = _upload(client, astronaut_jpeg, params={"trace": "false"}).json()
    assert body["fixations"] == [] and body["n_fixations"] >= 1


def test_every_policy_and_method_answers(client, astronaut_jpeg):
    for policy in ("kernel", "map", "random", "center"):
        r = _upload(client, astronaut_jpeg, params={"policy": policy, "seed": 3, "max_fixations": 3})
        assert r.status_code == 200, (policy, r.text)
    r = _upload(client, astronaut_jpeg, params={"method": "full", "scale_factor": 1.3})
    assert r.status_code == 200 and r.json()["method"] == "full"


def test_same_image_and_seed_same_answer(client, astronaut_jpeg):
    params = {"policy": "random", "seed": 7, "max_fixations": 6}
    a = _answer(_upload(client, astronaut_jpeg, params=params).json())
    b = _answer(_upload(client, astronaut_jpeg, params=params).json())
    assert a == b


def test_no_face_is_200_with_empty_faces(make_client, fake):
    c = make_client(fake.backends())
    r = c.post("/v1/detect", content=encode(gray_image(64, 64)), headers={"content-type": "image/png"})
    assert r.status_code == 200, r.text
    assert r.json()["faces"] == [] and r.json()["no_face_probability"] > 0.5


def test_blank_image_with_the_real_backend_is_200(client):
    r = client.post("/v1/detect", content=encode(gray_image(80, 60)), headers={"content-type": "image/png"})
    assert r.status_code == 200, r.text
    assert r.json()["image"]["width"] == 80


@pytest.mark.parametrize("method", ["mipomdp", "full"])
def test_coordinates_are_in_uploaded_pixels(make_client, fake, method):
    """The test detector finds the white square; the answer puts it where it is in the
    uploaded image, whatever the grid and the patches' scaling did in between."""
    c = make_client(fake.backends())
    square = (180, 60, 60)  # x, y, side in a 300 x 200 image
    png = encode(square_image(300, 200, square))
    body = c.post("/v1/detect", params={"method": method}, content=png, headers={"content-type": "image/png"}).json()
    face = body["faces"][0]
    x, y, side = square
    assert abs(face["center"]["x"] - (x + side / 2)) <= 300 / 21 and abs(face["center"]["y"] - (y + side / 2)) <= 200 / 21
    assert face["cell"] == {"col": int((x + side / 2) * 21 / 300), "row": int((y + side / 2) * 21 / 200)}
    box = face["box"]
    assert abs(box["x"] - x) <= 3 and abs(box["y"] - y) <= 3 and abs(box["w"] - side) <= 6, box
    assert face["probability"] > 0.5


def test_exif_orientation_is_applied(client):
    im = Image.new("RGB", (120, 60), "white")
    exif = im.getexif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise to display
    r = client.post("/v1/detect", content=encode(im, "JPEG", exif=exif.tobytes()),
                    headers={"content-type": "image/jpeg"})
    assert r.status_code == 200, r.text
    assert r.json()["image"] | {} == {"width": 60, "height": 120, "format": "JPEG", "frames": 1, "orientation": 6}


def test_visualize_returns_a_png_with_the_reconstruction_beside(client, astronaut_jpeg):
    r = client.post("/v1/detect/visualize", content=astronaut_jpeg, headers={"content-type": "image/jpeg"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png"
    im = Image.open(io.BytesIO(r.content))
    assert im.format == "PNG" and im.height == 256 and im.width > 2 * 256
    r = client.post("/v1/detect/visualize", params={"reconstruction": "false"}, content=astronaut_jpeg,
                    headers={"content-type": "image/jpeg"})
    assert Image.open(io.BytesIO(r.content)).size == (256, 256)
    assert "search;dur=" in r.headers["server-timing"]


def test_visualize_draws_onto_the_image(make_client, fake):
    c = make_client(fake.backends())
    png = c.post("/v1/detect/visualize", params={"reconstruction": "false"},
                 content=encode(gray_image(200, 200, 0)), headers={"content-type": "image/png"}).content
    drawn = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert drawn.shape == (200, 200, 3) and drawn.max() > 0  # the black image got boxes and a path


def test_visualize_of_a_large_image_is_shrunk(make_client, fake):
    c = make_client(fake.backends(), visualize_max_side=100)
    png = c.post("/v1/detect/visualize", params={"reconstruction": "false"},
                 content=encode(gray_image(400, 200)), headers={"content-type": "image/png"}).content
    assert Image.open(io.BytesIO(png)).size == (100, 50)


def test_visualize_shares_the_input_errors(client):
    assert_error(client.post("/v1/detect/visualize", content=b"nope", headers={"content-type": "image/png"}),
                 415, "unsupported_media_type")


def test_embedded_model_finds_grace_hopper(make_client, grace_hopper_jpeg):
    """The whole path with the shipped model (committed, so never missing): decode, search, schema."""
    from service.engine.backend import Backend
    from service.eye.model import default_model_dir

    c = make_client(Backend.load(default_model_dir()))
    for method in ("mipomdp", "full"):
        r = c.post("/v1/detect", params={"method": method}, files={"image": ("g.jpg", grace_hopper_jpeg, "image/jpeg")})
        assert r.status_code == 200, r.text
        faces = r.json()["faces"]
        assert len(faces) == 1, (method, r.json())
        cx, cy = faces[0]["center"]["x"], faces[0]["center"]["y"]
        assert 0.25 * 512 <= cx <= 0.8 * 512 and 0.05 * 600 <= cy <= 0.6 * 600, (method, faces)
    r = c.post("/v1/detect/visualize", files={"image": ("g.jpg", grace_hopper_jpeg, "image/jpeg")})
    assert r.status_code == 200 and r.headers["x-faces"] == "1"
