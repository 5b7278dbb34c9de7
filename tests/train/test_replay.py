"""The recorder and the replay environment: a replayed search is the real search."""

import cv2
import numpy as np
import pytest

from service.engine.backend import Backend, SearchRequest
from service.eye.kernel import RadialKernel
from service.eye.model import untrained_model
from service.eye.results import SearchOptions
from service.eye.search import search
from service.fit.dataset import LabelledImage
from service.sim.policies import BatchConvolutionalPolicy
from service.train.recorder import Recording, record_image, record_items
from service.train.replay import (
    ReplayEyeEnv,
    ReplayTrainOptions,
    TrainingPolicy,
    deployed_first_fixation,
    train_replay_kernel,
)
from service.train.replay_search import evaluate_replay, replay_search
from tests.eye.conftest import FaceAt, synthetic_tables


def two_squares(seed=0):
    """A 210 x 210 image with a big bright square and a small one (a distractor)."""
    img = np.random.default_rng(seed).integers(0, 60, (210, 210)).astype(np.uint8)
    img[152:172, 42:62] = 255
    img[20:26, 170:176] = 255
    return img


def noisy_model(seed=0):
    t = synthetic_tables()
    t = t * np.random.default_rng(seed).uniform(0.5, 1.5, t.shape)
    return untrained_model(t)


def a_kernel(n=21, seed=3):
    """A radial kernel unlike the heuristic (some far-field weight), to exercise the argmax."""
    base = RadialKernel.toolbox_heuristic(n)
    w = base.weights + np.random.default_rng(seed).normal(0, 5, base.weights.shape)
    return RadialKernel(n, w)


@pytest.mark.parametrize("kernel", [None, "other"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_replayed_search_is_the_real_search(kernel, seed):
    model = noisy_model(seed)
    if kernel:
        model = model.with_kernel(a_kernel(seed=seed))
    det = FaceAt()
    img = two_squares(seed)
    real = search(img, model, det, SearchOptions(trace=True))
    rec = record_image(img, model.plan(210, 210, det.window), det, model.fovea.count_cap)
    assert rec.shape == (441, 441) and rec.dtype == np.uint8
    out = replay_search(rec, 16 * 21 + 5, model.observation, model.kernel, SearchOptions(), model.no_face_prior)
    assert out.fixations == tuple(f.cell for f in real.fixations)
    assert len(out.fixations) == real.n_fixations >= 1
    assert out.map_cell == real.map_cell
    assert out.no_face_probability == pytest.approx(real.no_face_probability)
    assert out.grid_error == pytest.approx(np.hypot(real.map_cell[0] - 5, real.map_cell[1] - 16))
    assert 0.0 <= out.entropy <= np.log(441) + 1e-9


def test_recording_holds_each_fixations_symbols():
    model = noisy_model()
    det = FaceAt()
    img = two_squares()
    plan = model.plan(210, 210, det.window)
    rec = record_image(img, plan, det, model.fovea.count_cap)
    from service.eye.foveal_view import FovealView

    view = FovealView(img, plan, det, model.fovea.count_cap)
    for col, row in [(0, 0), (10, 10), (5, 16), (20, 3)]:
        syms, _ = view.look(col, row)
        np.testing.assert_array_equal(rec[row * 21 + col].reshape(21, 21), syms)
    assert rec[16 * 21 + 5].reshape(21, 21)[16, 5] > 0  # the square is seen at its cell


def test_record_items_decodes_like_the_service_and_replays_exactly(tmp_path):
    """The real Haar detector through the engine's Backend on two photos (files on disk)."""
    from skimage import data as skdata  # a declared test dependency

    astronaut_gray = cv2.cvtColor(skdata.astronaut(), cv2.COLOR_RGB2GRAY)
    model = untrained_model(synthetic_tables())
    backend = Backend(model)
    items = []
    for i, side in enumerate((200, 260)):
        img = cv2.resize(astronaut_gray, (side, int(side * 1.1)), interpolation=cv2.INTER_AREA)
        path = tmp_path / f"a{i}.png"
        cv2.imwrite(str(path), img)
        items.append(LabelledImage(path, cx=side * 0.45, cy=side * 0.25, size=side * 0.3, width=side, height=int(side * 1.1)))
    rec = record_items(items, backend, progress=False)
    assert rec.n_images == 2 and rec.names == ("a0.png", "a1.png") and rec.model_version == model.version
    assert rec.symbols.max() > 0  # the cascade found something
    rec.save(tmp_path / "r.npz")
    back = Recording.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.symbols, rec.symbols)
    assert back.names == rec.names and back.targets.tolist() == rec.targets.tolist()
    request = SearchRequest(options=SearchOptions(trace=True))
    for m, it in enumerate(items):
        res = backend.search(backend.decode(it.path.read_bytes(), request), request)
        out = replay_search(back.symbols[m], int(back.targets[m]), model.observation, model.kernel)
        assert out.fixations == tuple(f.cell for f in res.fixations)
        assert out.map_cell == res.map_cell
        col, row = it.cell(21)
        assert back.targets[m] == row * 21 + col


def tiny_recording(n=5, m=6, seed=0):
    """Symbols: a count of 3 at the face cell when it is within 1 cell of the fixation."""
    rng = np.random.default_rng(seed)
    N = n * n
    targets = rng.integers(N, size=m)
    sym = np.zeros((m, N, N), np.uint8)
    rows, cols = np.divmod(np.arange(N), n)
    for i, t in enumerate(targets):
        near = np.maximum(np.abs(rows - rows[t]), np.abs(cols - cols[t])) <= 1
        sym[i, near, t] = 3
    return Recording(sym, targets.astype(np.int64), tuple(f"f{i}" for i in range(m)), np.full((m, 2), 50))


def tiny_tables(n=5, cap=3):
    t = np.ones((2, n, n, cap + 1))
    t[0, :, :, 0] = 500.0
    t[1, :, :, 0] = 200.0
    t[1, :2, :2, 3] = 100.0
    t[1, :2, :2, 0] = 1.0
    from service.eye.observation import MultinomialObservationModel

    return MultinomialObservationModel(t)


def test_env_replays_recorded_symbols_and_stops_on_repeat():
    rec = tiny_recording()
    obs = tiny_tables()
    env = ReplayEyeEnv(obs, rec)
    rng = np.random.default_rng(0)
    b = env.reset(6, rng, images=np.arange(6))
    np.testing.assert_array_equal(env.targets, rec.targets)
    assert np.allclose(b, 1 / 25)
    b, info = env.step(rec.targets.copy(), rng)  # fixate each face
    np.testing.assert_array_equal(info["counts"], rec.symbols[np.arange(6), rec.targets])
    assert (b.argmax(axis=1) == rec.targets).all()
    llr = obs.batch_log_likelihood_ratio(rec.targets, info["counts"])
    expect = np.exp(llr - llr.max(axis=1, keepdims=True))
    np.testing.assert_allclose(b, expect / expect.sum(axis=1, keepdims=True))
    frozen = b.copy()
    b2, info = env.step(rec.targets.copy(), rng)  # a repeat: stopped, frozen
    assert info["done"].all() and np.allclose(b2, frozen)
    env.reset(100, rng)
    assert set(env.images.tolist()) <= set(range(6)) and len(set(env.images.tolist())) > 1
    np.testing.assert_array_equal(env.targets, rec.targets[env.images])
    with pytest.raises(ValueError):
        env.reset(3, rng, targets=np.zeros(3, int))


def test_training_policy_starts_as_deployed_and_masks_weights():
    k = RadialKernel.toolbox_heuristic(21)
    assert deployed_first_fixation(k) == 10 * 21 + 10  # the centre, by the tie-break
    far = RadialKernel(21, k.weights + 0.01 * (k.distances > 10))  # a far field that favours corners
    assert deployed_first_fixation(far) != 220
    mask = k.distances <= 2.9
    pol = TrainingPolicy(BatchConvolutionalPolicy(k), deployed_start=True, trainable=mask)
    flat = np.full((2, 441), 1 / 441)
    peaked = flat.copy()
    peaked[1] = 0.0
    peaked[1, 5] = 1.0
    p = pol.probs(np.vstack([flat[:1], peaked[1:]]))
    assert p[0, 220] == 1.0 and p[0].sum() == 1.0
    assert p[1, 5] > 0.5 and p[1, 220] < 1.0
    g = pol.reduce_grad(np.ones((441, 441)))
    assert (g[~mask] == 0).all() and (g[mask] > 0).all()
    assert pol.with_params(k.weights * 2).trainable is mask


def test_short_replay_training_raises_the_return_and_evaluates():
    rec = tiny_recording(m=12)
    obs = tiny_tables()
    opts = ReplayTrainOptions(epochs=30, episodes=48, horizon=6, lr=0.5, init_gain=1.0, deployed_start=False)
    kernel, result, history = train_replay_kernel(obs, rec, opts, np.random.default_rng(1), progress=False, snapshots=10)
    assert kernel.provenance["kind"] == "policy-gradient-replay" and len(history) == 4
    assert len(result.returns) == 30
    assert result.returns[-10:].mean() > result.returns[:10].mean()
    ev = evaluate_replay(rec, obs, kernel, SearchOptions(max_fixations=6))
    assert ev["n"] == 12 and 0 <= ev["hit_rate"] <= 1 and ev["mean_fixations"] >= 1
    assert 0.0 <= ev["mean_final_entropy"] < np.log(25)
    sampled = evaluate_replay(rec, obs, kernel, SearchOptions(sample=True, max_fixations=6), seeds=(0, 1))
    assert np.asarray(sampled["errors"]).shape == (2, 12)


def test_positive_weights_stay_positive_with_the_chain_rule():
    k = RadialKernel.toolbox_heuristic(21)
    mask = k.distances <= np.sqrt(8.0) + 1e-9
    pol = TrainingPolicy(BatchConvolutionalPolicy(k), deployed_start=False, trainable=mask, positive=mask)
    np.testing.assert_allclose(pol.kernel.weights, k.weights)
    np.testing.assert_allclose(pol.with_params(pol.params).kernel.weights, k.weights, rtol=1e-9, atol=1e-9)
    pushed = pol.with_params(pol.params - 100.0 * mask)  # a big step towards negative weights
    assert (pushed.kernel.weights[mask] > 0).all() and (pushed.kernel.weights[~mask] == 0).all()
    assert deployed_first_fixation(pushed.kernel) == 220
    # reduce_grad is d(sum g_w * w)/du: compare with a finite difference of w(u)
    rng = np.random.default_rng(0)
    g_theta = rng.normal(size=(441, 441))
    g_w = BatchConvolutionalPolicy(k).reduce_grad(g_theta)
    u = pushed.params
    eps = 1e-6
    num = (pushed.with_params(u + eps).kernel.weights - pushed.with_params(u - eps).kernel.weights) / (2 * eps)
    np.testing.assert_allclose(pushed.reduce_grad(g_theta), np.where(mask, g_w * num, 0.0), rtol=1e-5, atol=1e-8)
    with pytest.raises(ValueError):
        TrainingPolicy(BatchConvolutionalPolicy(k), positive=np.ones_like(mask))  # far weights start at 0
