"""/v1/track (WebSocket) and the stateless hint of /v1/detect, on the real engine with the
scripted square detector."""

import json
import threading

import pytest
from starlette.websockets import WebSocketDisconnect

from .helpers import DetectorControl, assert_error, encode, square_image


def frame(x, y=100, side=24, w=210, h=210) -> bytes:
    return encode(square_image(w, h, (x, y, side)), "PNG")


def answers(ws, n):
    return [json.loads(ws.receive_text()) for _ in range(n)]


def followed(c, url, xs):
    """The answers to frames of a square at ``xs``, sent one at a time over ``url``."""
    with c.websocket_connect(url) as ws:
        out = []
        for x in xs:
            ws.send_bytes(frame(x))
            out += answers(ws, 1)
    return out


def test_frames_are_followed_with_one_identity(make_client):
    c = make_client(DetectorControl().backends())
    out = followed(c, "/v1/track", [40 + 6 * t for t in range(5)])
    assert [a["index"] for a in out] == list(range(5))
    assert all(not a["skipped"] and len(a["faces"]) == 1 for a in out)
    assert out[0]["mode"] == "acquire" and {a["mode"] for a in out[1:]} == {"track"}
    assert {a["faces"][0]["track_id"] for a in out} == {1}
    for t, a in enumerate(out):
        f = a["faces"][0]
        assert set(f) == {"box", "center", "cell", "probability", "track_id"}
        assert abs(f["center"]["x"] - (52 + 6 * t)) <= 12 and a["width"] == 210


def test_a_client_may_ask_for_a_look_on_every_nth_frame_only(make_client):
    c = make_client(DetectorControl().backends())
    out = followed(c, "/v1/track?look_every=2", [40 + 4 * t for t in range(6)])
    assert [a["mode"] for a in out] == ["acquire", "track", "predict", "track", "predict", "track"]
    assert all(len(a["faces"]) == 1 and a["faces"][0]["track_id"] == 1 for a in out)
    assert out[2]["faces"][0]["center"]["x"] > out[1]["faces"][0]["center"]["x"]  # moved on, not repeated
    for bad in ("0", "5", "x"):
        with pytest.raises(WebSocketDisconnect) as e:
            with c.websocket_connect(f"/v1/track?look_every={bad}") as ws:
                ws.receive_text()
        assert e.value.code == 1008


def test_refused_frames_are_answered_not_dropped(make_client):
    c = make_client(DetectorControl().backends(), max_body_bytes=5000, track_max_fps=0.01)
    big = frame(40, w=1200, h=900) + b"\0" * 6000
    with c.websocket_connect("/v1/track") as ws:
        ws.send_bytes(frame(40))
        ws.send_bytes(frame(44))  # within 100 s of the last accepted: rate
        ws.send_bytes(big)
        ws.send_text("hello")
        got = {a["index"]: a for a in answers(ws, 4)}
    assert not got[0]["skipped"] and got[0]["faces"]
    assert (got[1]["reason"], got[2]["reason"], got[3]["reason"]) == ("rate", "too_large", "binary_frames_only")
    assert all(got[i]["skipped"] and got[i]["faces"] == [] for i in (1, 2, 3))


def test_a_frame_that_waits_too_long_is_answered_late(make_client):
    control = DetectorControl(gate=threading.Event())
    c = make_client({"haar": control.backend()})
    with c.websocket_connect("/v1/track") as ws:
        ws.send_bytes(frame(40))  # blocks on the gate while being tracked
        ws.send_bytes(frame(44))
        ws.send_bytes(frame(48))  # replaces frame 1 in the one-frame slot
        first = answers(ws, 1)[0]
        control.gate.set()
        rest = answers(ws, 2)
    assert first == {**first, "index": 1, "skipped": True, "reason": "late"}
    assert sorted(a["index"] for a in rest) == [0, 2] and all(a["faces"] for a in rest)


def test_a_deeper_queue_tracks_the_waiting_frames_in_order(make_client):
    """``track_queue_frames=2``: two frames wait while one is tracked; a third pushes the
    oldest out (``late``), and the waiting ones are then tracked oldest first."""
    control = DetectorControl(gate=threading.Event())
    c = make_client({"haar": control.backend()}, track_queue_frames=2)
    with c.websocket_connect("/v1/track") as ws:
        ws.send_bytes(frame(40))  # blocks on the gate while being tracked
        for x in (44, 48, 52):
            ws.send_bytes(frame(x))  # 1 and 2 wait; 3 pushes 1 out
        first = answers(ws, 1)[0]
        control.gate.set()
        rest = answers(ws, 3)
    assert first == {**first, "index": 1, "skipped": True, "reason": "late"}
    assert [a["index"] for a in rest] == [0, 2, 3] and all(a["faces"] and not a["skipped"] for a in rest)
    assert [a["mode"] for a in rest[1:]] == ["track", "track"]


def test_bad_bytes_and_idle_connections(make_client):
    c = make_client(DetectorControl().backends(), track_idle_timeout_s=0.3)
    with c.websocket_connect("/v1/track") as ws:
        ws.send_bytes(b"not an image")
        (a,) = answers(ws, 1)
        assert a["skipped"] and a["reason"] == "unsupported_media_type"
        with pytest.raises(WebSocketDisconnect) as e:
            ws.receive_text()
    assert e.value.code == 1000


def test_refused_connections(make_client):
    c = make_client(DetectorControl().backends(), api_key="sekrit")
    with pytest.raises(WebSocketDisconnect) as e:
        with c.websocket_connect("/v1/track") as ws:
            ws.receive_text()
    assert e.value.code == 1008
    with c.websocket_connect("/v1/track", headers={"X-API-Key": "sekrit"}) as ws:
        ws.send_bytes(frame(40))
        assert answers(ws, 1)[0]["faces"]
    with pytest.raises(WebSocketDisconnect) as e:
        with c.websocket_connect("/v1/track?detector=cnn", headers={"X-API-Key": "sekrit"}) as ws:
            ws.receive_text()
    assert e.value.code == 1008


def test_detect_takes_a_hint_from_the_last_answer(make_client):
    c = make_client(DetectorControl().backends())
    img = frame(40)
    plain = c.post("/v1/detect", content=img, headers={"content-type": "image/png"}).json()
    box = plain["faces"][0]["box"]
    hint = f"{box['x'] + 4},{box['y']},{box['w']},{box['h']}"
    r = c.post(f"/v1/detect?prior_box={hint}", content=frame(44), headers={"content-type": "image/png"})
    assert r.status_code == 200, r.text
    hinted = r.json()
    assert hinted["faces"] and abs(hinted["faces"][0]["center"]["x"] - 56) <= 12
    assert hinted["n_fixations"] >= 1
    cell = plain["faces"][0]["cell"]
    r = c.post(f"/v1/detect?prior_cell={cell['col']},{cell['row']}", content=img, headers={"content-type": "image/png"})
    assert r.status_code == 200 and r.json()["faces"]
    for query, code in [("prior_cell=21,0", "validation_error"), ("prior_cell=1,1&prior_box=1,1,5,5", "validation_error"),
                        ("prior_box=1,1,0,5", "validation_error"), ("prior_box=a", "validation_error"),
                        ("prior_box=900,900,5,5", "invalid_image"),
                        ("prior_cell=1,1&method=full", "option_not_applicable")]:
        assert_error(c.post(f"/v1/detect?{query}", content=img, headers={"content-type": "image/png"}), 422, code)


def panned(t, side=24, w=210, h=210) -> bytes:
    """Frame t of a camera panning 3 px a frame over a grey triangle wave (neighbouring
    frames' thumbnails differ by ~12 grey levels, frames 5 apart by more than the cut
    threshold of 30), a white square standing still in the frame."""
    from PIL import Image
    import numpy as np

    v = (np.abs(((np.arange(w) + 3 * t) % 120) - 60) * 4).astype(np.uint8)
    im = np.broadcast_to(v, (h, w)).copy()
    im[100:100 + side, 60:60 + side] = 255
    return encode(Image.fromarray(im), "PNG")


def test_a_frame_after_late_ones_is_tracked_not_taken_for_a_cut(make_client):
    """The late frames are told to the tracker (their thumbnails chain the cut test), so
    the next tracked frame, 5 frames after the last, is tracked rather than acquired."""
    control = DetectorControl(gate=threading.Event())
    c = make_client({"haar": control.backend()})
    with c.websocket_connect("/v1/track") as ws:
        ws.send_bytes(panned(0))  # blocks on the gate while being tracked
        for t in range(1, 6):
            ws.send_bytes(panned(t))  # 1-4 answered late, 5 waits in the slot
        late = answers(ws, 4)
        control.gate.set()
        rest = {a["index"]: a for a in answers(ws, 2)}
    assert [a["reason"] for a in late] == ["late"] * 4
    assert rest[0]["mode"] == "acquire" and rest[0]["faces"]
    assert rest[5]["mode"] == "track" and rest[5]["faces"]


def test_a_timed_out_step_ends_before_the_next_one_starts(make_client):
    """A step answered ``timeout`` still runs on its search thread; the next frame waits
    for it rather than stepping the same tracker from a second thread (2 threads here)."""
    control = DetectorControl(gate=threading.Event())
    c = make_client({"haar": control.backend()}, request_timeout_s=0.2)
    with c.websocket_connect("/v1/track") as ws:
        ws.send_bytes(frame(40))  # blocks on the gate past the deadline
        (first,) = answers(ws, 1)
        calls = control.calls
        ws.send_bytes(frame(44))  # must not reach the detector while frame 0 still runs
        threading.Event().wait(0.5)
        assert control.calls == calls
        control.gate.set()
        (second,) = answers(ws, 1)
    assert first == {**first, "index": 0, "skipped": True, "reason": "timeout"}
    assert second["index"] == 1 and not second["skipped"] and second["faces"]


def test_the_sweeps_setting_reaches_the_tracker(make_client):
    from service.api.track_routes import new_tracker
    from service.eye.tracking import STREAM_OPTIONS, TrackerOptions

    backend = DetectorControl().backends()["haar"]
    model = new_tracker(backend, 2).options  # the service's default
    assert {k: getattr(model, k) for k in STREAM_OPTIONS} == STREAM_OPTIONS and model.max_faces == 2
    finer = new_tracker(backend, 1, "finer").options
    assert finer.sweep_face_px == TrackerOptions().sweep_face_px > 0 and finer.wide_from_lost and finer.scan_new_scene
    assert not model.scan_new_scene  # a stream is not scanned whole at a cut (nor decoded in full for it)
    scanned = new_tracker(backend, 1, scan_scale=0.75).options
    assert scanned.scan_new_scene and scanned.scan_scale == 0.75 and scanned.sweep_face_px == 0.0  # still the model's sweeps
    assert new_tracker(backend, 1, "finer", scan_scale=0.5).options.scan_scale == 1.0  # the tracker's own defaults


def test_the_streams_scan_scale_is_one_scan_even_for_a_detector_that_rescans(monkeypatch):
    """``track_scan_scale`` keeps the meaning it was measured with: a new scene scanned at that
    scale only, though the detector's own tracker (the CNN's) scans coarse first, then every pixel."""
    from service.api.track_routes import new_tracker
    from service.eye import tracker_options as to

    monkeypatch.setitem(to.DETECTOR_TRACKING, "square", {"scan_scale": 0.75, "rescan_full": True})
    backend = DetectorControl().backends()["haar"]  # its detector is "square"
    assert new_tracker(backend, 1, "finer").options.rescan_full  # the tracker's own defaults
    scanned = new_tracker(backend, 1, scan_scale=0.5).options
    assert (scanned.scan_new_scene, scanned.scan_scale, scanned.rescan_full) == (True, 0.5, False)


def test_the_streams_sweeps_keep_their_measured_period_when_the_detectors_own_differ(monkeypatch):
    """The stream's sweeps (either kind) search the whole frame on every 5th frame, as they were
    measured, though the detector's own tracker (the CNN's) sweeps with one fixation every 8th."""
    from service.api.track_routes import new_tracker
    from service.eye import tracker_options as to

    monkeypatch.setitem(to.DETECTOR_TRACKING, "square", {"sweep_fixations": 1, "sweep_every": 8})
    backend = DetectorControl().backends()["haar"]  # its detector is "square"
    model = new_tracker(backend, 1).options
    finer = new_tracker(backend, 1, "finer").options
    assert (model.sweep_every, model.sweep_fixations) == (5, to.MODEL_SWEEPS["sweep_fixations"]) == (5, 2)
    defaults = to.TrackerOptions()
    assert (finer.sweep_every, finer.sweep_fixations) == (5, 1) == (defaults.sweep_every, defaults.sweep_fixations)
    assert to.detector_options("square").sweep_every == 8  # the tracker's own


def test_the_reacquire_and_scan_settings_reach_the_tracker(make_client, monkeypatch):
    from service.api import track_routes

    backend = DetectorControl().backends()["haar"]
    assert track_routes.new_tracker(backend, 1).options.reacquire_at_once  # the function's default
    assert not track_routes.new_tracker(backend, 1, reacquire="next_frame").options.reacquire_at_once
    made = []
    real = track_routes.new_tracker
    monkeypatch.setattr(track_routes, "new_tracker", lambda *a: made.append(real(*a)) or made[-1])
    c = make_client({"haar": DetectorControl().backend()}, track_reacquire="next_frame", track_scan_scale=0.75)
    with c.websocket_connect("/v1/track?detector=haar") as ws:
        ws.send_bytes(encode(square_image(200, 200, (60, 60, 40))))
        assert not json.loads(ws.receive_text())["skipped"]
    assert [(t.options.reacquire_at_once, t.options.scan_new_scene, t.options.scan_scale) for t in made] == [(False, True, 0.75)]
