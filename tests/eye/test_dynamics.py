import numpy as np
import pytest

from service.eye.belief import Belief
from service.eye.dynamics import Dynamics, PriorBelief, box_prior, cell_prior, posterior_state
from service.eye.grid import Grid, Rect
from service.eye.local_look import WindowedObservation, local_plan, local_scales
from service.eye.results import SearchOptions
from service.eye.search import search


def peaked(n=21, cell=(10, 10)):
    face = np.zeros((n, n))
    face[cell[1], cell[0]] = 1.0
    return face


def test_still_dynamics_change_nothing():
    face = np.random.default_rng(0).random((21, 21))
    face *= 0.7 / face.sum()
    out, none = Dynamics(sigma=0, leak=0, vanish=0, appear=0).predict(face, 0.3)
    np.testing.assert_allclose(out, face)
    assert none == pytest.approx(0.3)


def test_diffusion_spreads_mass_around_the_face_and_keeps_it():
    out, none = Dynamics(sigma=1.0, leak=0.0, vanish=0.0, appear=0.0).predict(peaked(), 0.0)
    assert out.sum() + none == pytest.approx(1.0)
    assert out[10, 10] < 0.5 and out[10, 11] > 0.05 and out[11, 10] == pytest.approx(out[10, 11])
    assert np.unravel_index(np.argmax(out), out.shape) == (10, 10)
    assert out[0, 0] < 1e-10  # far cells get (almost) nothing without a leak


def test_leak_reaches_every_cell_and_vanish_feeds_no_face():
    out, none = Dynamics(sigma=0.5, leak=0.1, vanish=0.2, appear=0.0).predict(peaked() * 0.9, 0.1)
    assert out.min() > 0
    assert none == pytest.approx(0.9 * 0.2 + 0.1)
    assert out.sum() + none == pytest.approx(1.0)


def test_appear_turns_no_face_into_a_uniform_face():
    out, none = Dynamics(appear=0.5).predict(np.zeros((5, 5)), 1.0)
    assert none == pytest.approx(0.5)
    np.testing.assert_allclose(out, 0.5 / 25)


def test_border_mass_stays_on_the_grid():
    out, none = Dynamics(sigma=2.0, leak=0.0, vanish=0.0, appear=0.0).predict(peaked(cell=(0, 0)), 0.0)
    assert out.sum() == pytest.approx(1.0) and none == pytest.approx(0.0)


@pytest.mark.parametrize("kw", [{"sigma": -1}, {"leak": 1.5}, {"vanish": 1.0}, {"appear": -0.1}])
def test_bad_dynamics_are_refused(kw):
    with pytest.raises(ValueError):
        Dynamics(**kw)


def test_dynamics_round_trip_as_dict():
    d = Dynamics(sigma=2.5, leak=0.01, vanish=0.1, appear=0.3)
    assert Dynamics.from_dict(d.to_dict()) == d


def test_uniform_prior_belief_is_the_plain_belief():
    ev = np.random.default_rng(1).normal(size=(7, 7))
    a, b = Belief(7, 0.4), PriorBelief(np.ones((7, 7)), 0.4)
    a.update(ev)
    b.update(ev)
    np.testing.assert_allclose(a.probabilities(), b.probabilities())
    mask = np.zeros((7, 7), bool)
    mask[2:4, 2:4] = True
    a.suppress(mask)
    b.suppress(mask)
    np.testing.assert_allclose(a.probabilities(), b.probabilities(), atol=1e-12)


def test_prior_belief_follows_its_prior_and_posterior_state_ignores_suppression():
    b = PriorBelief(peaked(7, (5, 1)) + 0.01, 0.2)
    assert b.map_cell() == (5, 1)
    before, none = posterior_state(b)
    b.suppress(peaked(7, (5, 1)).astype(bool))
    assert b.map_cell() != (5, 1)
    after, none_after = posterior_state(b)
    np.testing.assert_allclose(before, after)
    assert none == pytest.approx(0.2) and none_after == pytest.approx(0.2)


def test_box_and_cell_priors():
    grid = Grid(210, 210, 21)
    face, none = box_prior(grid, Rect(40, 150, 20, 20), 0.1)
    assert face[16, 5] == pytest.approx(0.9) and face.sum() == pytest.approx(0.9) and none == 0.1
    with pytest.raises(ValueError):
        cell_prior(21, (21, 0))


def test_search_starts_from_the_initial_belief(synthetic_model, fake_detector):
    """The first fixation of fixate-MAP goes where the initial belief says, not to the centre."""
    img = np.zeros((210, 210), np.uint8)
    opts = SearchOptions(policy="map", max_fixations=1)
    plain = search(img, synthetic_model, fake_detector, opts)
    hinted = search(img, synthetic_model, fake_detector, opts, initial_belief=PriorBelief(peaked(21, (3, 17)) + 1e-3, 0.5))
    assert plain.fixations[0].cell != (3, 17)
    assert hinted.fixations[0].cell == (3, 17)


def test_windowed_evidence_is_zero_outside_the_look(synthetic_model, fake_detector):
    plan = local_plan(synthetic_model, 210, 210, 7, fake_detector.window)
    assert plan.scales[0] == 7 and local_scales(synthetic_model, 7) == (7, 3)
    obs = WindowedObservation(synthetic_model.observation, plan)
    counts = np.zeros((21, 21), int)
    e = obs.evidence((10, 10), counts, [])
    inner = synthetic_model.observation.evidence((10, 10), counts, [])
    assert np.all(e[:7] == 0) and np.all(e[:, 14:] == 0)
    np.testing.assert_allclose(e[7:14, 7:14], inner[7:14, 7:14])
    assert inner[0, 0] != 0
    with pytest.raises(ValueError):
        local_scales(synthetic_model, 4)


def test_a_tracking_look_can_be_coarser_for_a_large_face():
    import dataclasses

    from service.eye.fovea import FoveaOptions
    from service.eye.model import untrained_model

    model = untrained_model(fovea=FoveaOptions(max_patch=(320, 240), min_face_px=24))
    fine = local_plan(model, 1280, 720, 7, (10, 10))
    coarse = local_plan(model, 1280, 720, 7, (10, 10), min_face_px=60)
    assert fine.shrink[0] == pytest.approx(2.4) and coarse.shrink[0] == pytest.approx(6.0)
    assert local_plan(model, 1280, 720, 7, (10, 10), min_face_px=10).shrink == fine.shrink  # never finer than the model
    paper = dataclasses.replace(model, fovea=FoveaOptions())
    assert local_plan(paper, 1280, 720, 7, (20, 20), min_face_px=60) == local_plan(paper, 1280, 720, 7, (20, 20))


def test_several_elapsed_frames_are_several_prediction_steps():
    dyn = Dynamics(sigma=1.0, leak=0.05, vanish=0.05, appear=0.2)
    face, none = peaked() * 0.8, 0.2
    once = dyn.predict(face, none)
    twice = dyn.predict(*once)
    out, out_none = dyn.predict(face, none, steps=2)
    np.testing.assert_allclose(out, twice[0])
    assert out_none == pytest.approx(twice[1])
    assert out.max() < once[0].max()  # more frames, a wider belief
    with pytest.raises(ValueError):
        dyn.predict(face, none, steps=0)
