"""An option repeated with different values in the query or in the form is refused with
422, not decided silently by which one came last; the same value twice is fine (a form
field overriding the query's is the documented precedence, tests/api/test_detect.py).
/v1/track refuses an unknown or contradicting query parameter at the handshake."""

import pytest
from starlette.websockets import WebSocketDisconnect

from .helpers import DetectorControl, assert_error, encode, square_image


def _png() -> bytes:
    return encode(square_image(210, 210, (60, 80, 24)), "PNG")


@pytest.mark.parametrize("url, form, where", [
    ("/v1/detect?max_faces=2&max_faces=3", None, "query"),
    ("/v1/detect", {"max_faces": ["2", "3"]}, "form"),
    ("/v1/detect/batch", {"trace": ["false", "true"]}, "form"),
    ("/v1/detect/batch?trace=true&trace=false", None, "query"),
])
def test_contradicting_options_are_refused(make_client, url, form, where):
    c = make_client(DetectorControl().backends())
    r = c.post(url, data=form, files={"image": ("a.png", _png(), "image/png")})
    err = assert_error(r, 422, "validation_error")
    assert err["details"][0]["loc"][0] == where
    assert "different values" in err["message"]


def test_the_same_value_twice_is_answered(make_client):
    c = make_client(DetectorControl().backends())
    r = c.post("/v1/detect?max_faces=2&max_faces=2&trace=false", data={"max_faces": "2"},
               files={"image": ("a.png", _png(), "image/png")})
    assert r.status_code == 200, r.text


@pytest.mark.parametrize("query", ["?foo=1", "?max_faces=1&max_faces=2"])
def test_the_track_handshake_refuses_what_it_would_ignore(make_client, query):
    c = make_client(DetectorControl().backends())
    with pytest.raises(WebSocketDisconnect) as e:
        with c.websocket_connect("/v1/track" + query) as ws:
            ws.receive_text()
    assert e.value.code == 1008
    with c.websocket_connect("/v1/track?max_faces=2&max_faces=2") as ws:
        ws.send_bytes(_png())
        assert ws.receive_json()["index"] == 0
