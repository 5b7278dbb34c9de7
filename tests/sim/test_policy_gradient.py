"""Policy gradient (Section IV-A, Appendix eqs. 23-26)."""

import numpy as np
import pytest

from service.eye.kernel import RadialKernel
from service.sim.fpoc import HumanFPOC
from service.sim.ipomdp import GaussianIPOMDP
from service.sim.policies import (
    BatchConvolutionalPolicy,
    LogisticPolicy,
    sample_categorical,
    softmax,
)
from service.sim.policy_gradient import (
    TrainOptions,
    discounted_to_go,
    fixate_target_reward,
    grad_log_policy,
    infomax_reward,
    run_epoch,
    train,
)


def _log_p(theta, b, a):
    return np.log(softmax(b[None] @ theta.T)[0, a])


def test_score_of_the_softmax_matches_finite_differences():
    rng = np.random.default_rng(0)
    N = 6
    theta = rng.normal(scale=2.0, size=(N, N))
    b = rng.dirichlet(np.ones(N))
    a = 2
    p = softmax(b[None] @ theta.T)
    g = grad_log_policy(p, b[None], np.array([a]))[0]
    h = 1e-6
    fd = np.empty_like(theta)
    for j in range(N):
        for i in range(N):
            t1, t2 = theta.copy(), theta.copy()
            t1[j, i] += h
            t2[j, i] -= h
            fd[j, i] = (_log_p(t1, b, a) - _log_p(t2, b, a)) / (2 * h)
    np.testing.assert_allclose(g, fd, atol=1e-7)
    # eq. 25: d p_a / d theta[a, i] = b_i p_a (1 - p_a); eq. 26 (rows j != a): -b_i p_a p_j
    pa = p[0, a]
    np.testing.assert_allclose(pa * g[a], b * pa * (1 - pa))
    np.testing.assert_allclose(pa * g[0], -b * pa * p[0, 0])


def test_tied_score_matches_finite_differences_of_the_kernel_weights():
    rng = np.random.default_rng(1)
    n = 4
    pol = BatchConvolutionalPolicy(RadialKernel(n, rng.normal(scale=3.0, size=10)))
    b = rng.dirichlet(np.ones(n * n))
    a = 5
    g = pol.reduce_grad(grad_log_policy(pol.probs(b[None]), b[None], np.array([a]))[0])
    h = 1e-6
    fd = np.empty(pol.params.size)
    for m in range(fd.size):
        w1, w2 = pol.params.copy(), pol.params.copy()
        w1[m] += h
        w2[m] -= h
        fd[m] = (np.log(pol.with_params(w1).probs(b[None])[0, a])
                 - np.log(pol.with_params(w2).probs(b[None])[0, a])) / (2 * h)
    np.testing.assert_allclose(g, fd, atol=1e-7)


def test_discounted_to_go_equals_the_eligibility_trace_sum():
    rng = np.random.default_rng(2)
    T, P, beta = 7, 5, 0.75
    g = rng.normal(size=(T, P))   # per-step scores
    r = rng.normal(size=T)        # r_{t+1}
    z = np.zeros(P)
    delta = np.zeros(P)
    for t in range(T):
        z = beta * z + g[t]
        delta += r[t] * z
    G = discounted_to_go(r[:, None], beta)[:, 0]
    np.testing.assert_allclose((G[:, None] * g).sum(axis=0), delta)


def test_run_epoch_equals_a_naive_per_step_trace_implementation():
    n, E = 3, 5
    env = GaussianIPOMDP(n, HumanFPOC())
    pol = BatchConvolutionalPolicy(RadialKernel(n, np.linspace(2.0, -1.0, 6)))
    opts = TrainOptions(episodes=E, baseline=False, stop_entropy=None, reward="infomax")
    grad, ret, _ = run_epoch(env, pol, opts, np.random.default_rng(3))

    rng = np.random.default_rng(3)
    b = env.reset(E, rng)
    z = np.zeros((E, 9, 9))
    delta = np.zeros((9, 9))
    total = np.zeros(E)
    for _ in range(env.N):
        p = pol.probs(b)
        a = sample_categorical(p, rng)
        z = opts.beta * z + grad_log_policy(p, b, a)
        b, _ = env.step(a, rng)
        r = infomax_reward(b, a)
        total += r
        delta += np.einsum("e,eji->ji", r, z)
    np.testing.assert_allclose(grad, pol.reduce_grad(delta), rtol=1e-9, atol=1e-9)
    assert ret == pytest.approx(total.mean())


def test_rewards():
    b = np.array([[0.5, 0.5, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(infomax_reward(b, np.array([0, 0])), [-np.log(2), 0.0])
    np.testing.assert_allclose(fixate_target_reward(b, np.array([1, 0])), [0.5, 1.0])


def _mean_return(env, pol, seed, E=3000):
    rng = np.random.default_rng(seed)
    b = env.reset(E, rng)
    tot = np.zeros(E)
    for _ in range(env.N):
        b, _ = env.step(pol.act(b, rng), rng)
        tot += infomax_reward(b, None)
    return tot.mean()


@pytest.mark.parametrize("full", [False, True])
def test_short_seeded_training_raises_the_expected_return(full):
    n = 4
    env = GaussianIPOMDP(n, HumanFPOC(deg_per_cell=3.0))
    start = LogisticPolicy.zeros(n) if full else BatchConvolutionalPolicy.zeros(n)
    opts = TrainOptions(epochs=40, episodes=60, lr=0.05 if not full else 0.5)
    res = train(env, start, opts, np.random.default_rng(4), progress=False)
    before = _mean_return(env, start, 11)
    after = _mean_return(env, res.policy, 11)
    assert after > before + 0.3, (before, after)
    assert res.returns.shape == (40,)
    # reproducible
    res2 = train(env, start, opts, np.random.default_rng(4), progress=False)
    np.testing.assert_array_equal(res.policy.params, res2.policy.params)


def test_learned_kernel_round_trips_through_save_and_load(tmp_path):
    env = GaussianIPOMDP(3, HumanFPOC())
    res = train(env, BatchConvolutionalPolicy.zeros(3, {"reward": "infomax"}),
                TrainOptions(epochs=3, episodes=10), np.random.default_rng(5), progress=False)
    k = res.policy.kernel
    k.save(tmp_path / "k.npz")
    k2 = RadialKernel.load(tmp_path / "k.npz")
    assert k2.n == 3 and k2.provenance == {"reward": "infomax"}
    np.testing.assert_array_equal(k2.weights, k.weights)
    b = np.random.default_rng(6).dirichlet(np.ones(9), size=4)
    np.testing.assert_allclose(BatchConvolutionalPolicy(k2).probs(b), res.policy.probs(b))
