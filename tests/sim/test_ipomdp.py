"""The batched I-POMDP: observations (eq. 16) and the belief update (eq. 18)."""

import numpy as np
import pytest

from service.sim.fpoc import CameraFPOC, HumanFPOC
from service.sim.ipomdp import GaussianIPOMDP, log_belief_update, normalise_log


def _bayes(prior, obs, d_k):
    """Direct Bayes with full Gaussian likelihoods: p(o | S=i) = prod_j N(o_j; d_jk [i=j], 1)."""
    N = len(prior)
    post = np.empty(N)
    for i in range(N):
        mean = np.zeros(N)
        mean[i] = d_k[i]
        post[i] = prior[i] * np.prod(np.exp(-0.5 * (obs - mean) ** 2))
    return post / post.sum()


def test_belief_update_matches_direct_bayes():
    rng = np.random.default_rng(0)
    N = 9
    prior = rng.dirichlet(np.ones(N), size=3)
    obs = rng.normal(size=(3, N))
    d_k = rng.uniform(0, 3, size=(3, N))
    post = np.exp(log_belief_update(np.log(prior), obs, d_k))
    for e in range(3):
        np.testing.assert_allclose(post[e], _bayes(prior[e], obs[e], d_k[e]), rtol=1e-10)


def test_normalise_log_is_stable_for_huge_values():
    lb = normalise_log(np.array([[1000.0, 999.0, -1e6]]))
    np.testing.assert_allclose(np.exp(lb).sum(), 1.0)
    assert np.exp(lb[0, 0]) == pytest.approx(1 / (1 + np.exp(-1)))


def test_reset_and_step_shapes_and_prior():
    env = GaussianIPOMDP(5, HumanFPOC())
    rng = np.random.default_rng(1)
    b = env.reset(7, rng)
    assert b.shape == (7, 25) and env.targets.shape == (7,)
    np.testing.assert_allclose(b, 1 / 25)
    b2, info = env.step(np.arange(7), rng)
    assert b2.shape == (7, 25) and info["observation"].shape == (7, 25)
    np.testing.assert_allclose(b2.sum(axis=1), 1.0)


def test_observation_mean_is_d_at_the_target_and_zero_elsewhere():
    env = GaussianIPOMDP(3, HumanFPOC())
    rng = np.random.default_rng(2)
    E = 40000
    env.reset(E, rng, targets=np.full(E, 4))
    obs = env.observe(np.zeros(E, np.int64), rng)  # fixate the corner, target at the center
    assert obs[:, 4].mean() == pytest.approx(env.D[0, 4], abs=0.03)
    assert obs[:, 4].std() == pytest.approx(1.0, abs=0.02)
    np.testing.assert_allclose(np.delete(obs, 4, axis=1).mean(axis=0), 0.0, atol=0.03)


def test_fixating_the_target_concentrates_belief_on_it():
    env = GaussianIPOMDP(5, HumanFPOC())
    rng = np.random.default_rng(3)
    tg = rng.integers(0, 25, size=200)
    b = env.reset(200, rng, tg)
    for _ in range(6):
        b, _ = env.step(tg, rng)
    assert np.mean(b.argmax(axis=1) == tg) > 0.95


def test_camera_outside_the_field_of_view_leaves_belief_unchanged():
    env = GaussianIPOMDP(7, CameraFPOC(radius=1.0))
    rng = np.random.default_rng(4)
    b0 = env.reset(5, rng)
    b, _ = env.step(np.zeros(5, np.int64), rng)  # corner: sees only 3 cells
    far = env.D[0] == 0
    # the cells out of view keep equal (renormalised) beliefs
    np.testing.assert_allclose(b[:, far] / b[:, far][:, :1], 1.0)
    assert not np.allclose(b, b0)


def test_seeded_runs_are_reproducible():
    def run(seed):
        env = GaussianIPOMDP(4, HumanFPOC())
        rng = np.random.default_rng(seed)
        b = env.reset(10, rng)
        for t in range(3):
            b, _ = env.step(np.full(10, t), rng)
        return b

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))
