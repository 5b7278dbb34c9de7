import numpy as np
import pytest

from service.eye import symbols
from service.eye.fovea import FoveaOptions, plan_fovea
from service.eye.foveal_view import FovealView, fixation_symbols
from service.eye.observation import MultinomialObservationModel


def test_count_alphabet_is_the_capped_count():
    counts = np.array([[0, 1, 5, 12]])
    assert symbols.encode(counts, None, 9).tolist() == [[0, 1, 5, 9]]
    assert symbols.n_symbols(9) == 10


def test_confidence_alphabet_bins_the_best_score():
    bins = (0.2, 0.5, 0.8)
    counts = np.array([0, 1, 1, 1, 2, 7, 1])
    best = np.array([0.0, 0.25, 0.6, 0.95, 0.3, 0.85, 0.1])
    # 0 -> "no box"; else 1 + (min(c, 3) - 1) * 3 + bin; a score under the first edge is bin 0
    assert symbols.encode(counts, best, 3, bins).tolist() == [0, 1, 2, 3, 4, 9, 1]
    assert symbols.n_symbols(3, bins) == 10
    assert symbols.describe(3, bins)[:3] == ["0", "1@0.20", "1@0.50"]
    assert len(symbols.describe(3, bins)) == 10


def test_bins_must_increase():
    with pytest.raises(ValueError):
        FoveaOptions(confidence_bins=(0.5, 0.2))
    with pytest.raises(ValueError):
        FoveaOptions(confidence_bins=(0.2, 1.5))


class ScoredDetector:
    """One box in the middle of every patch whose score is the patch's mean brightness."""

    window = (10, 10)
    min_votes = 1

    def detect_scored(self, gray, min_size=0, max_size=0):
        h, w = gray.shape
        return np.array([[w // 2 - 5, h // 2 - 5, 10, 10]], np.int32), np.array([gray.mean() / 255.0])


def test_scored_fixation_symbols_agree_with_the_view_and_fit_tables():
    gray = np.full((192, 180), 200, np.uint8)  # score 0.78 -> bin 1 of (0.2, 0.5, 0.8)
    fov = FoveaOptions(count_cap=3, confidence_bins=(0.2, 0.5, 0.8))
    plan = plan_fovea(180, 192, fov, 21, (10, 10))
    view = FovealView(gray, plan, ScoredDetector(), fov.count_cap, fov.confidence_bins)
    allsym = fixation_symbols(plan, view.all_patch_looks(), fov.count_cap, fov.confidence_bins)
    for col, row in [(0, 0), (10, 10), (20, 3)]:
        sym, _ = view.look(col, row)
        assert np.array_equal(allsym[row * 21 + col], sym)
        assert set(np.unique(sym)) <= {0, 2, 5, 8}  # 1, 2 or 3 boxes, all in bin 1
    inc = MultinomialObservationModel.increments((10, 10), allsym, fov.n_symbols)
    assert inc.shape == (2, 21, 21, 10)
    assert inc.sum() == 441 * 441  # one symbol per (fixation, cell)
