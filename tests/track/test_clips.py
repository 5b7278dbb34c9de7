import json

import cv2
import numpy as np
import pytest

from service.fit.dataset import DatasetError
from service.track.clip_set import generate_clips, load_clips
from service.track.clips import MIN_SEGMENT, ClipOptions, segment_starts, smooth_path
from service.track.frames import read_frames

SMALL = dict(width=160, height=96, frames=30, n=2, seed=3, cuts=1, min_face=14, max_face=30)


def test_clips_have_exact_labels_and_cuts(tmp_path, fake_faces):
    out = tmp_path / "clips"
    summaries = generate_clips(fake_faces, ClipOptions(**SMALL), out, video=True)
    assert len(summaries) == 2 and all(s["frames"] == 30 for s in summaries)
    clips = load_clips(out)
    assert [c.name for c in clips] == ["clip0001", "clip0002"]
    checked = 0
    for clip in clips:
        assert len(clip.cuts) == 1 and clip.cuts[0] >= MIN_SEGMENT
        for path, labels in zip(clip.frames, clip.labels):
            img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            assert img.shape == (96, 160)
            for f in labels["faces"]:
                if not f["visible"]:
                    continue
                x, y = f["center"]
                s = f["size"]
                # the white face square fills the middle of the label box
                core = img[int(y - s / 6):int(y + s / 6) + 1, int(x - s / 6):int(x + s / 6) + 1]
                assert core.mean() > 200, (clip.name, labels["index"], f)
                assert 0 <= x - s / 2 and x + s / 2 <= 160
                checked += 1
    assert checked > 20
    index = json.loads((out / "clips.json").read_text())
    assert index["options"]["frames"] == 30 and "GENKI" in (out / "SOURCE.md").read_text()
    assert sum(1 for _ in read_frames(out / "clip0001.avi")) == 30


def test_the_same_seed_makes_the_same_clips(tmp_path, fake_faces):
    generate_clips(fake_faces, ClipOptions(**{**SMALL, "n": 1}), tmp_path / "a")
    generate_clips(fake_faces, ClipOptions(**{**SMALL, "n": 1}), tmp_path / "b")
    generate_clips(fake_faces, ClipOptions(**{**SMALL, "n": 1, "seed": 4}), tmp_path / "c")
    a, b, c = ((tmp_path / d / "clip0001" / "labels.json").read_text() for d in "abc")
    assert a == b and a != c


def test_clip_sets_refuse_bad_input(tmp_path, fake_faces):
    with pytest.raises(ValueError):
        ClipOptions(width=32)
    with pytest.raises(ValueError):
        ClipOptions(min_face=400)
    with pytest.raises(DatasetError):
        load_clips(tmp_path)
    out = tmp_path / "clips"
    generate_clips(fake_faces, ClipOptions(**{**SMALL, "n": 1}), out)
    with pytest.raises(ValueError, match="not empty"):
        generate_clips(fake_faces, ClipOptions(**{**SMALL, "n": 1}), out)
    (out / "clip0001" / "frame00003.jpg").unlink()
    with pytest.raises(DatasetError, match="missing"):
        load_clips(out)


def test_paths_stay_in_bounds_and_segments_are_long_enough():
    rng = np.random.default_rng(0)
    p = smooth_path(rng, 100, np.array([5.0, 5.0]), np.zeros(2), np.full(2, 10.0), np.full(2, 50.0))
    assert p.shape == (100, 2) and p.min() >= 0 and p.max() <= 10
    assert np.abs(np.diff(p, axis=0)).max() < 10
    starts = segment_starts(rng, 60, 3)
    assert starts[0] == 0 and np.all(np.diff(starts + [60]) >= MIN_SEGMENT)
    assert segment_starts(rng, 20, 3) == [0]


def test_read_frames_refuses_what_it_cannot_read(tmp_path):
    with pytest.raises(FileNotFoundError):
        list(read_frames(tmp_path / "nothing"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no frames"):
        list(read_frames(tmp_path / "empty"))
    (tmp_path / "junk.mp4").write_bytes(b"not a video")
    with pytest.raises(ValueError):
        list(read_frames(tmp_path / "junk.mp4"))
    sizes = tmp_path / "sizes"
    sizes.mkdir()
    cv2.imwrite(str(sizes / "a.png"), np.zeros((30, 40), np.uint8))
    cv2.imwrite(str(sizes / "b.png"), np.zeros((31, 40), np.uint8))
    with pytest.raises(ValueError, match="change size"):
        list(read_frames(sizes))


def _two_face_shares(tmp_path, fake_faces, group: bool) -> tuple[float, float]:
    """(share of two-face scenes' frames with both faces whole in view, least gap between
    the faces' centres in face sides)."""
    opts = ClipOptions(**{**SMALL, "width": 320, "height": 192, "min_face": 20, "max_face": 40, "n": 4, "frames": 60,
                          "faces_per_scene": 2, "group_faces": group})
    out = tmp_path / ("group" if group else "apart")
    generate_clips(fake_faces, opts, out)
    both = frames = 0
    gap = np.inf
    for clip in load_clips(out):
        for labels in clip.labels:
            faces = labels["faces"]
            if len(faces) < 2:
                continue
            frames += 1
            both += all(f["visible"] for f in faces)
            (ax, ay), (bx, by) = faces[0]["center"], faces[1]["center"]
            gap = min(gap, np.hypot(ax - bx, ay - by) / ((faces[0]["size"] + faces[1]["size"]) / 2))
    assert frames > 30
    return both / frames, gap


def test_grouped_faces_are_in_view_together_and_apart(tmp_path, fake_faces):
    together, gap = _two_face_shares(tmp_path, fake_faces, group=True)
    apart, _ = _two_face_shares(tmp_path, fake_faces, group=False)
    assert together > apart + 0.2 and together > 0.4
    assert gap >= 1.0  # never on top of each other
