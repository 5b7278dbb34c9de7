import numpy as np

from service.eye.observation import MultinomialObservationModel
from service.train.eye_training import (
    EyeTrainOptions,
    MultinomialEyeEnv,
    train_eye_kernel,
)


def foveal_tables(n=5, cap=3):
    """A face is seen (count >= 1) only within 1 cell of the fixation."""
    t = np.ones((2, n, n, cap + 1))
    t[0, :, :, 0] = 200.0
    t[1, :, :, 0] = 200.0
    t[1, :2, :2, 0] = 2.0
    t[1, :2, :2, 2] = 100.0
    return MultinomialObservationModel(t)


def test_env_belief_update_and_stop_rule():
    env = MultinomialEyeEnv(foveal_tables(), stop_on_repeat=True)
    rng = np.random.default_rng(0)
    b = env.reset(64, rng, targets=np.full(64, 12))  # the face at the center cell
    assert np.allclose(b, 1 / 25)
    b, info = env.step(np.full(64, 12), rng)  # fixate the face
    assert (b.argmax(axis=1) == 12).mean() > 0.9
    frozen = b.copy()
    b2, info = env.step(np.full(64, 12), rng)  # a repeat: stopped, belief frozen
    assert info["done"].all()
    assert np.allclose(b2, frozen)


def test_short_training_raises_the_return():
    obs = foveal_tables()
    opts = EyeTrainOptions(epochs=40, episodes=64, horizon=8, lr=0.05, init_gain=0.0)
    kernel, result = train_eye_kernel(obs, opts, np.random.default_rng(1), progress=False)
    assert kernel.n == 5 and kernel.provenance["reward"].startswith("infomax")
    assert result.returns[-10:].mean() > result.returns[:10].mean()


def test_env_uses_the_eyes_observation_model():
    """The simulated eye draws and weighs counts with the eye's own model, one search at a time."""
    obs = foveal_tables()
    n = obs.n
    rng = np.random.default_rng(4)
    faces, fixations = rng.integers(n * n, size=6), rng.integers(n * n, size=6)
    batch = obs.batch_sample_counts(faces, fixations, np.random.default_rng(7))
    one_rng = np.random.default_rng(7)
    for e, (f, k) in enumerate(zip(faces, fixations)):
        face, fix = divmod(int(f), n)[::-1], divmod(int(k), n)[::-1]  # (col, row)
        single = obs.sample_counts(face, fix, one_rng)[0]
        np.testing.assert_array_equal(batch[e], single.ravel())
        np.testing.assert_array_equal(
            obs.batch_log_likelihood_ratio(fixations[e : e + 1], batch[e : e + 1])[0],
            obs.log_likelihood_ratio(fix, single).ravel(),
        )
