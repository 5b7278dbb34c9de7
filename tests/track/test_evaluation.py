import dataclasses
import json

import cv2
import numpy as np
import pytest

from service.engine.backend import Backend
from service.fit.dataset import DatasetError
from service.eye.grid import Grid, Rect
from service.eye.model import untrained_model
from service.eye.results import Face
from service.eye.cut_test import CUT_SCORE
from service.eye.tracking import TrackerOptions
from service.eye.tracks import TrackedFace
from service.track.clip_set import Clip, load_clips
from service.track.evaluation import fit_cut_threshold, method_set, ratios, run_methods, select_dynamics
from service.track.methods import FrameAnswer, FrameMethod, answer_json, tracker_options
from service.track.scoring import reacquisition, score_frame, summarize
from tests.eye.conftest import FaceAt, synthetic_tables
from tests.fakes import GivenDetector


def label(cx, cy, visible=True, partial=False, cut=False, size=20):
    return {"index": 0, "cut": cut, "faces": [{"id": 1, "center": [cx, cy], "size": size, "visible": visible, "partial": partial}]}


def answer(*centers, map_cell=(0, 0)):
    faces = tuple(TrackedFace(Face(Rect(int(x) - 10, int(y) - 10, 20, 20), (x, y), (0, 0), 0.9), 1) for x, y in centers)
    return FrameAnswer(faces, map_cell, 5.0, 1, "track")


def test_frames_are_scored_by_the_hit_rule():
    grid = Grid(210, 210, 21)  # 10 px cells
    assert score_frame(grid, label(55, 55), answer((62, 58))).hits == 1
    far = score_frame(grid, label(55, 55), answer((95, 55), map_cell=(6, 5)))
    assert far.hits == 0 and far.errors == [1.0]  # the MAP cell is nearer than the reported face
    empty = {"index": 0, "cut": False, "faces": []}
    assert score_frame(grid, empty, answer((10, 10))).false_positive
    partial = score_frame(grid, label(5, 5, visible=False, partial=True), answer((5, 5)))
    assert not partial.empty and partial.faces == 0 and not partial.false_positive


def test_reacquisition_counts_frames_from_the_cut():
    grid = Grid(210, 210, 21)
    labels = ([label(55, 55)] * 3 + [label(150, 150, cut=True)] + [label(150, 150)] * 3
              + [label(30, 30, cut=True)] + [label(30, 30)] * 2)
    answers = [answer((55, 55))] * 3 + [answer((55, 55))] * 2 + [answer((150, 150))] * 2 + [answer()] * 3
    scores = [score_frame(grid, lb, a) for lb, a in zip(labels, answers)]
    clip = Clip("c", (), tuple(labels))
    assert clip.cuts == (3, 7)
    assert reacquisition(clip, scores) == [3, None]
    s = summarize(scores, reacquisition(clip, scores))
    assert s["cuts"] == 2 and s["reacquired_within_3"] == 0.5 and s["never_reacquired"] == 1
    assert s["hit_rate"] == pytest.approx(5 / 10)


def test_cut_threshold_separates_labelled_cuts():
    score = np.array([1.0, 2.0, 3.0, 40.0, 2.5, 35.0])
    cut = np.array([False, False, False, True, False, True])
    t, errors = fit_cut_threshold(score, cut)
    assert 3.0 < t < 35.0 and errors == 0


def write_square_clip(root, name, positions, cut_at=None):
    """A clip of dark 210x210 frames with a bright 20 px square (FaceAt sees it)."""
    folder = root / name
    folder.mkdir(parents=True)
    frames = []
    for i, (x, y) in enumerate(positions):
        img = np.full((210, 210), 40 if cut_at is not None and i >= cut_at else 0, np.uint8)
        img[y:y + 20, x:x + 20] = 255
        cv2.imwrite(str(folder / f"frame{i:05d}.png"), img)
        frames.append({"index": i, "file": f"frame{i:05d}.png", "cut": i == cut_at,
                       "faces": [{"id": 1, "center": [x + 10, y + 10], "size": 20, "visible": True, "partial": False}]})
    (folder / "labels.json").write_text(json.dumps({"clip": name, "frames": frames}))


@pytest.fixture
def square_backend():
    return Backend(untrained_model(synthetic_tables(), detector=GivenDetector(detector=FaceAt())))


def test_every_method_runs_on_the_same_frames_and_tracking_looks_less(tmp_path, square_backend):
    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(6)] + [(150, 30)] * 4, cut_at=6)
    clips = load_clips(tmp_path)
    run = run_methods(clips, square_backend, method_set(square_backend, TrackerOptions(cut_threshold=0.3)))
    m = run["methods"]
    assert set(m) == {"track", "eye", "full"} and all(s["frames"] == 10 for s in m.values())
    assert m["track"]["hit_rate"] >= 0.9 and m["track"]["reacquired_within_3"] == 1.0
    assert m["track"]["modes"] == {"acquire": 2, "track": 8}
    assert len(run["frames"]["track"]) == 10 and run["frames"]["track"][6]["mode"] == "acquire"
    r = ratios(m)
    assert set(r) >= {"track_over_eye_mean_ms", "track_over_full_mean_ms", "track_minus_full_hit_rate"}


def test_the_toolbox_anchor_runs_only_when_asked_and_is_compared(tmp_path, square_backend):
    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(6)], cut_at=None)
    clips = load_clips(tmp_path)
    assert set(method_set(square_backend, TrackerOptions())) == {"track", "eye", "full"}
    run = run_methods(clips, square_backend, method_set(square_backend, TrackerOptions(), ["track", "toolbox"]))
    m = run["methods"]["toolbox"]
    assert m["frames"] == 6 and m["modes"] == {"toolbox": 6} and m["hit_rate"] >= 0.8
    assert "track_over_toolbox_mean_ms" in ratios(run["methods"])


def test_track_json_schema(square_backend):
    m = FrameMethod("eye", square_backend)
    img = np.zeros((210, 210), np.uint8)
    img[150:170, 40:60] = 255
    out = answer_json(0, m(img))
    assert set(out) == {"index", "ms", "faces"}
    (f,) = out["faces"]
    assert set(f) == {"box", "center", "probability", "track_id"} and len(f["box"]) == 4 and f["track_id"] == 1
    with pytest.raises(ValueError):
        FrameMethod("nope", square_backend)


def test_select_dynamics_fits_the_cut_test_and_names_its_score(tmp_path, square_backend):
    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(6)] + [(150, 30)] * 4, cut_at=6)
    sel = select_dynamics(load_clips(tmp_path), square_backend, TrackerOptions(), sigmas=[1.0], leaks=[0.05])
    assert len(sel["grid"]) == 1 and sel["cut_test"]["errors"] == 0 and sel["cut_test"]["labelled_cuts"] == 1
    assert sel["cut_test"]["max_score_without_cut"] < sel["chosen"]["cut_threshold"] < sel["cut_test"]["min_score_at_cut"]
    assert sel["chosen"]["cut_score"] == CUT_SCORE and sel["grid"][0]["reacquired_within_3"] == 1.0


def test_tracker_options_read_a_selection_file(tmp_path):
    path = tmp_path / "sel.json"
    dynamics = {"sigma": 2.0, "leak": 0.2, "vanish": 0.05, "appear": 0.2}
    path.write_text(json.dumps({"chosen": {"dynamics": dynamics, "cut_threshold": 0.25, "cut_score": CUT_SCORE}}))
    o = tracker_options(path, max_faces=2)
    assert o.dynamics.sigma == 2.0 and o.cut_threshold == 0.25 and o.max_faces == 2
    path.write_text(json.dumps({"chosen": {"dynamics": dynamics, "cut_threshold": 26.9}}))  # the thumbnail test's
    old = tracker_options(path)
    assert old.dynamics.sigma == 2.0 and old.cut_threshold == TrackerOptions().cut_threshold
    assert o.wide.fallback == "none" and tracker_options(path, acquire_fallback="full").wide.fallback == "full"
    path.write_text("{}")
    with pytest.raises(ValueError):
        tracker_options(path)
    with pytest.raises(FileNotFoundError):
        tracker_options(tmp_path / "missing.json")


def test_compare_looks_runs_every_variant_beside_eye_and_full(tmp_path, square_backend):
    from service.eye.fovea import FoveaOptions
    from service.track.looks import BEFORE, FOVEA, VARIANT_SETS, compare_looks

    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(5)])
    variants = {"before": BEFORE, "chosen": {}}
    res = compare_looks(load_clips(tmp_path), square_backend, TrackerOptions(cut_threshold=0.3), variants)
    assert set(res["variants"]) == {"before", "chosen"} and {"eye", "full"} <= set(res)
    chosen = res["variants"]["chosen"]
    assert chosen["frames"] == 5 and chosen["modes"] == {"acquire": 1, "track": 4} and set(chosen["mode_ms"]) == {"acquire", "track"}
    assert res["variants"]["before"]["options"]["window_faces"] == 3.0
    for variants in VARIANT_SETS.values():
        for kw in variants.values():
            assert set(kw) - {FOVEA} <= set(TrackerOptions.__dataclass_fields__)
            assert set(kw.get(FOVEA, {})) <= set(FoveaOptions.__dataclass_fields__)
    from service.eye.tracker_options import FINER_SWEEPS, detector_options

    cnn = detector_options("cnn")  # today's CNN defaults: the model's sweeps, a look on every second frame
    asked = dataclasses.replace(cnn, **VARIANT_SETS["tracker-sweeps"]["the finer sweeps (the default)"])
    assert (asked.look_every, asked.drift) == (1, False)  # a set asked before that choice runs as it did then
    assert {k: getattr(asked, k) for k in FINER_SWEEPS} == FINER_SWEEPS
    assert (cnn.scan_scale, cnn.rescan_full) == (0.75, True)  # today's CNN: a new scene scanned coarse first
    assert (asked.scan_scale, asked.rescan_full) == (1.0, False)  # ... and a set asked before that, at every pixel
    first = dataclasses.replace(cnn, **VARIANT_SETS["scan-coarse-first"][
        "a new scene scanned at 0.75 of its side first, at every pixel if that keeps no face"])
    assert (first.scan_scale, first.rescan_full, first.rescan_min_score) == (0.75, True, 0.0)
    assert (cnn.sweep_fixations, cnn.sweep_every) == (1, 8)  # today's CNN: one-fixation sweeps, every 8th frame searched whole
    assert (first.sweep_fixations, first.sweep_every) == (2, 5)  # ... a set asked before, with the sweeps of its day
    assert (asked.sweep_fixations, asked.sweep_every) == (1, 5)  # ... and before those, the finer sweeps' one fixation
    haar = detector_options("haar")  # today's cascade: the CNN's lighter sweeps
    assert (haar.sweep_face_px, haar.sweep_fixations, haar.sweep_every) == (0.0, 1, 8)
    cascade_asked = dataclasses.replace(haar, **VARIANT_SETS["cascade-look-every"]["a look on every frame (the default)"])
    assert {k: getattr(cascade_asked, k) for k in FINER_SWEEPS} == FINER_SWEEPS  # a cascade set of its day: the finer sweeps


def test_a_fovea_variant_runs_on_its_own_model_beside_its_own_eye(tmp_path, square_backend):
    from service.track.looks import FOVEA, compare_looks, with_fovea

    assert with_fovea(square_backend, None) is square_backend
    other = with_fovea(square_backend, {"input_multiple": 32})
    assert other.model.fovea.input_multiple == 32 and square_backend.model.fovea.input_multiple == 1
    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(5)])
    variants = {"planned": {}, "padded": {FOVEA: {"input_multiple": 32}}}
    res = compare_looks(load_clips(tmp_path), square_backend, TrackerOptions(cut_threshold=0.3), variants)
    assert set(res["variants"]) == {"planned", "padded"}
    assert {"eye", "eye, padded", "full"} <= set(res) and "eye, planned" not in res
    assert res["variants"]["padded"]["options"] == {FOVEA: {"input_multiple": 32}}


def test_sweep_fixations_replace_the_built_in_ones():
    from service.eye.tracker_options import LIGHT_SWEEPS

    for detector in ("haar", "cnn"):  # both detectors' own sweeps: the model's resolution, one fixation, every 8th frame
        own = tracker_options(detector=detector)
        assert {k: getattr(own, k) for k in LIGHT_SWEEPS} == LIGHT_SWEEPS and own.sweep_fixations == 1
    assert TrackerOptions().sweep_every == 5 and TrackerOptions().sweep_face_px > 0  # the defaults: the finer sweeps
    three = tracker_options(sweep_fixations=3, acquire_fallback="full", detector="haar")
    assert three.sweep_fixations == 3 and three.wide.fallback == "full" and three.sweep_every == 8


def test_score_track_scores_outside_answers_as_evaluate_track_scores_its_own(tmp_path, square_backend):
    """A tracker's answers written in ``track``'s schema score exactly as the same method
    scored in process (hits, errors, false positives, cuts); a bad file is refused."""
    from service.track.evaluation import clip_frames
    from service.track.external import made_by, score_answers

    data, answers = tmp_path / "clips", tmp_path / "answers"
    data.mkdir(), answers.mkdir()
    (data / "clips.json").write_text("{}")
    write_square_clip(data, "clip0001", [(40 + 5 * t, 150) for t in range(6)] + [(150, 30)] * 4, cut_at=6)
    write_square_clip(data, "clip0002", [(100, 100 - 4 * t) for t in range(5)])
    clips = load_clips(data)
    options = TrackerOptions(cut_threshold=0.3)
    own = run_methods(clips, square_backend, {"eye": FrameMethod("eye", square_backend, options)})["methods"]["eye"]
    method = FrameMethod("eye", square_backend, options)
    for clip in clips:
        method.reset()
        frames = [answer_json(i, method(gray)) for i, gray in enumerate(clip_frames(clip))]
        (answers / f"{clip.name}.json").write_text(json.dumps({"method": "eye", "frames": frames}))
    outside = score_answers(clips, answers)
    assert made_by(clips, answers) == {"method": "eye"}
    for key in ("frames", "visible_faces", "hit_rate", "face_free_frames", "cuts", "reacquired_within_3", "never_reacquired"):
        assert outside[key] == own[key], key
    assert outside["hit_rate"] > 0.5  # the eye finds most squares: the comparison is not of empty answers
    (answers / "clip0002.json").write_text(json.dumps({"frames": frames[:-1]}))
    with pytest.raises(ValueError, match="clip0002"):
        score_answers(clips, answers)
    (answers / "clip0002.json").unlink()
    with pytest.raises(FileNotFoundError, match="clip0002"):
        score_answers(clips, answers)


def test_a_detectors_own_tracking_choices_apply_to_its_trackers_only(tmp_path, monkeypatch):
    from service.api.track_routes import new_tracker
    from service.eye import tracker_options as to
    from tests.api.helpers import DetectorControl

    monkeypatch.setitem(to.DETECTOR_TRACKING, "haar", {"look_every": 3, "drift": True})
    monkeypatch.setitem(to.DETECTOR_TRACKING, "square", {"look_every": 2})  # the test backend's detector
    assert to.detector_options("haar").look_every == 3 and to.detector_options("haar").drift
    assert to.detector_options("cnn") == TrackerOptions(**to.LIGHT_SWEEPS, look_every=2, drift=True, scan_scale=0.75,
                                                        rescan_full=True, rescan_min_score=0.7)  # the CNN's own
    assert to.detector_options("other") == TrackerOptions()  # a detector without choices: the defaults
    assert to.detector_options("haar", look_every=1, max_faces=2).look_every == 1  # a caller's field wins
    path = tmp_path / "sel.json"
    path.write_text(json.dumps({"chosen": {"dynamics": {"sigma": 2.0}, "cut_threshold": 0.25, "cut_score": CUT_SCORE}}))
    o = tracker_options(path, detector="haar")
    assert o.look_every == 3 and o.dynamics.sigma == 2.0 and tracker_options(path).look_every == 2  # the CNN's
    backend = DetectorControl().backends()["haar"]  # its detector is "square"
    assert new_tracker(backend, 1).options.look_every == 2  # the WebSocket's too
    monkeypatch.setitem(to.SERVICE_LOOK_EVERY, "square", 1)  # a stream that keeps a look on every frame
    assert new_tracker(backend, 1).options.look_every == 1 and not new_tracker(backend, 1).options.drift
    assert new_tracker(backend, 1, "finer").options.look_every == 1  # with the finer sweeps too
    assert new_tracker(backend, 1, look_every=3).options.look_every == 3  # the client's


def test_a_stream_is_scored_on_every_frame_sent_a_skipped_frame_as_no_face(tmp_path):
    """``score_stream`` (the WebSocket load test's labelled score): frame ``i`` is the clip's
    ``i % len``; a frame answered ``skipped``, or not at all, found nothing."""
    from service.track.clip_set import load_clip
    from service.track.external import score_stream

    write_square_clip(tmp_path, "clip0001", [(40, 150), (100, 100)])
    clip = load_clip(tmp_path / "clip0001")
    at = {0: [50, 160], 1: [110, 110]}

    def answer(i, skipped=False):
        x, y = at[i % 2]
        return {"index": i, "skipped": True, "reason": "late", "faces": []} if skipped else \
            {"index": i, "ms": 5.0, "faces": [{"box": {"x": x - 10, "y": y - 10, "w": 20, "h": 20},  # the API's form
                                               "center": {"x": x, "y": y}, "probability": 0.9}]}

    answers = {0: answer(0), 1: answer(1), 2: answer(2, skipped=True), 3: answer(3)}
    scored = score_stream(clip, answers, sent=5)  # frame 4 was sent and never answered
    assert (scored["frames"], scored["visible_faces"], scored["hit_rate"]) == (5, 5, 0.6)
    wrong = {**answers, 3: {"index": 3, "ms": 5.0, "faces": [{"box": [0, 0, 20, 20], "probability": 0.9}]}}
    assert score_stream(clip, wrong, sent=4)["hit_rate"] == 0.5
    with pytest.raises(KeyError):  # an answer that was not skipped has its faces
        score_stream(clip, {0: {"index": 0, "ms": 5.0}}, sent=1)
    with pytest.raises(DatasetError, match="not a labelled clip"):
        load_clip(tmp_path)
