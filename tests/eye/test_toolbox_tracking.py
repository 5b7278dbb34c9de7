import numpy as np
import pytest

from service.eye.toolbox_tracking import TOOLBOX_CELL_LEAK, ToolboxTracker, toolbox_dynamics


def frame(*squares, size=210):
    """A dark frame with bright 20x20 squares at the given top-left corners."""
    img = np.zeros((size, size), np.uint8)
    for x, y in squares:
        img[y:y + 20, x:x + 20] = 255
    return img


def test_the_prediction_is_the_toolbox_adding_a_constant_and_smoothing():
    rng = np.random.default_rng(0)
    b = np.zeros((21, 21))
    b[5:16, 5:16] = rng.random((11, 11))  # mass away from the borders, where OpenCV's border rule differs
    b /= b.sum()
    out, none = toolbox_dynamics(21).predict(b, 0.0)
    # the toolbox: cvAddS(0.001), cvSmooth(CV_GAUSSIAN, 5, 0, 0.25), then the update's normalisation
    k = np.exp(-0.5 * (np.arange(-2, 3) / 0.25) ** 2)
    k /= k.sum()
    added = np.pad(b + TOOLBOX_CELL_LEAK, 2, mode="edge")
    rows = sum(k[i] * added[i:i + 21, :] for i in range(5))
    smooth = sum(k[j] * rows[:, j:j + 21] for j in range(5))
    np.testing.assert_allclose(out, smooth / smooth.sum(), rtol=1e-6, atol=1e-9)
    assert none == 0.0
    assert toolbox_dynamics(21).leak == pytest.approx(0.441 / 1.441)


def test_one_fixation_per_frame_follows_a_moving_face(synthetic_model, fake_detector):
    tr = ToolboxTracker(synthetic_model, fake_detector)
    steps = [tr.step(frame((40 + 6 * t, 150))) for t in range(8)]
    assert all(s.result.n_fixations == 1 for s in steps)
    for t, s in enumerate(steps[2:], 2):
        assert abs(s.face.center[0] - (40 + 6 * t + 10)) <= 15 and abs(s.face.center[1] - 160) <= 15
    assert steps[-1].face.probability > steps[0].face.probability  # the carried belief sharpens


def test_it_answers_a_place_on_every_frame_and_reset_forgets(synthetic_model, fake_detector):
    tr = ToolboxTracker(synthetic_model, fake_detector)
    for _ in range(4):
        tr.step(frame((40, 150)))
    empty = tr.step(frame())
    assert empty.face.cell[1] >= 15  # no "no face": the belief still points at the last face
    tr.reset()
    assert tr.step(frame()).face.probability < empty.face.probability
