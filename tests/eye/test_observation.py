import numpy as np
import pytest

from service.eye.observation import MultinomialObservationModel


def test_increments_on_a_tiny_synthetic_stream():
    # 3x3 grid, cap 2; the face is in the centre; every fixation sees one box at the face
    n, cap = 3, 2
    counts = np.zeros((n * n, n, n), int)
    counts[:, 1, 1] = 1
    inc = MultinomialObservationModel.increments((1, 1), counts, cap + 1)
    assert inc.shape == (2, n, n, cap + 1)
    assert inc.sum() == n * n * n * n  # one increment per (fixation, cell)
    assert inc[1].sum() == n * n  # the face cell once per fixation
    # face cell seen from the centre fixation: |dy|=|dx|=0, count 1
    assert inc[1, 0, 0, 1] == 1
    # seen from the four corners: |dy|=|dx|=1
    assert inc[1, 1, 1, 1] == 4
    # background cells never have a count
    assert inc[0, :, :, 1:].sum() == 0


def test_tables_and_probabilities_eqs_21_22():
    inc = np.zeros((2, 3, 3, 3))
    inc[1, 0, 0, 2] = 7  # at fixation, a face gives count 2 seven times
    m = MultinomialObservationModel.from_increments(inc)
    p = m.probabilities
    assert np.allclose(p.sum(axis=-1), 1)
    assert p[1, 0, 0, 2] == pytest.approx(8 / 10)  # (7 + 1) / (7 + 3)
    assert p[0, 0, 0, 2] == pytest.approx(1 / 3)  # prior only
    assert m.log_ratio_table[0, 0, 2] == pytest.approx(np.log(0.8) - np.log(1 / 3))


def test_log_likelihood_ratio_indexing_by_offset():
    rng = np.random.default_rng(0)
    t = rng.uniform(1, 5, size=(2, 5, 5, 4))
    m = MultinomialObservationModel(t)
    counts = rng.integers(0, 4, size=(5, 5))
    llr = m.log_likelihood_ratio((1, 3), counts)  # fixation col 1, row 3
    for r in range(5):
        for c in range(5):
            dy, dx = abs(r - 3), abs(c - 1)
            assert llr[r, c] == pytest.approx(m.log_ratio_table[dy, dx, counts[r, c]])


def test_counts_above_cap_use_the_cap_bin():
    m = MultinomialObservationModel(np.ones((2, 3, 3, 3)) + np.arange(3))
    a = m.log_likelihood_ratio((0, 0), np.full((3, 3), 2))
    b = m.log_likelihood_ratio((0, 0), np.full((3, 3), 50))
    assert np.array_equal(a, b)


def test_sampling_matches_the_fitted_distribution():
    t = np.ones((2, 3, 3, 3))
    t[1, 0, 0] = [1, 1, 98]  # at the fixation, the face almost always gives count 2
    m = MultinomialObservationModel(t)
    s = m.sample_counts((1, 1), (1, 1), np.random.default_rng(0), size=2000)
    assert s.shape == (2000, 3, 3)
    assert (s[:, 1, 1] == 2).mean() == pytest.approx(0.98, abs=0.02)
    assert (s[:, 0, 0] == 2).mean() == pytest.approx(1 / 3, abs=0.05)


def test_rejects_bad_tables():
    with pytest.raises(ValueError):
        MultinomialObservationModel(np.zeros((2, 3, 3, 3)))
    with pytest.raises(ValueError):
        MultinomialObservationModel(np.ones((3, 3, 3)))
