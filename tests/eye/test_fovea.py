import numpy as np
import pytest

from service.eye.fovea import FoveaOptions, FovealView, fixation_counts, plan_fovea


class CountingDetector:
    """A fake detector: one box in the middle of every patch, counting calls."""

    window = (20, 20)

    def __init__(self):
        self.calls = 0
        self.shapes = []

    def detect(self, gray, min_size=0, max_size=0):
        self.calls += 1
        self.shapes.append(gray.shape)
        h, w = gray.shape
        return np.array([[w // 2 - 5, h // 2 - 5, 10, 10]], np.int32)


def test_paper_size_rule_drops_small_scales():
    # 3 cells of a 180x192 image are ~26x27 px < 45x60 -> dropped; 9 cells ~77x82 ok
    plan = plan_fovea(180, 192, FoveaOptions(), 21, (20, 20))
    assert plan.scales == (21, 15, 9)
    assert plan.common_size == (77, 82)
    # a large landscape image keeps all four scales: 3 cells of 630x420 = 90x60 >= 60x45
    plan = plan_fovea(630, 420, FoveaOptions(), 21, (20, 20))
    assert plan.scales == (21, 15, 9, 3)
    assert plan.common_size == (90, 60)


def test_size_rule_is_orientation_aware():
    # 3 cells of 420x630 (portrait) = 60x90: needs 45 wide x 60 tall -> kept
    assert plan_fovea(420, 630, FoveaOptions(), 21, (20, 20)).scales[-1] == 3
    # 3 cells of 350x1050 = 50x150: wide enough for portrait (45) -> kept
    assert plan_fovea(350, 1050, FoveaOptions(), 21, (20, 20)).scales[-1] == 3
    # but the same 50 px would be too narrow for a landscape image (needs 60)
    assert plan_fovea(350, 300, FoveaOptions(), 21, (20, 20)).scales[-1] != 3


def test_patches_are_centred_and_clamped_at_borders():
    plan = plan_fovea(630, 630, FoveaOptions(), 21, (20, 20))
    # centre: concentric
    assert plan.patch_span(9, 10, 10) == (6, 6)
    # corner: clamped inside the grid, still 9 cells
    assert plan.patch_span(9, 0, 0) == (0, 0)
    assert plan.patch_span(9, 20, 20) == (12, 12)
    assert plan.patch_span(21, 3, 17) == (0, 0)  # the 21-cell patch is the whole image
    r = plan.patch_rect(21, 3, 17)
    assert (r.x, r.y, r.w, r.h) == (0, 0, 630, 630)
    for p in plan.patches(20, 0):
        assert p.rect.x + p.rect.w <= 630 and p.rect.y + p.rect.h <= 630 and p.rect.x >= 0


def test_patches_repeat_but_are_computed_once():
    gray = np.zeros((192, 180), np.uint8)
    det = CountingDetector()
    plan = plan_fovea(180, 192, FoveaOptions(), 21, det.window)
    view = FovealView(gray, plan, det)
    view.look(10, 10)
    assert det.calls == 3
    view.look(10, 10)
    assert det.calls == 3  # all cached
    view.look(0, 0)
    assert det.calls == 5  # the whole-image patch is shared
    view.look(1, 1)  # clamps to the same 9- and 15-cell patches as (0, 0)? 15 -> (0,0), 9 -> (0,0)
    assert det.calls == 5
    counts = view.all_patch_counts()
    assert det.calls == plan.n_distinct_patches == 1 + 49 + 169
    assert len(counts) == plan.n_distinct_patches
    assert all(s == (82, 77) for s in det.shapes)  # every patch shrunk to the common size


def test_boxes_map_back_to_image_pixels_and_counts_cap():
    gray = np.zeros((192, 180), np.uint8)
    det = CountingDetector()
    plan = plan_fovea(180, 192, FoveaOptions(count_cap=2), 21, det.window)
    view = FovealView(gray, plan, det, count_cap=2)
    counts, looks = view.look(10, 10)
    # every patch is centred on the centre cell, so all 3 boxes land there; capped at 2
    assert counts[10, 10] == 2 and counts.sum() == 2
    whole = looks[0]
    bx, by, bw, bh = whole.boxes[0]
    assert bx + bw / 2 == pytest.approx(180 / 2, abs=3)
    assert by + bh / 2 == pytest.approx(192 / 2, abs=3)
    assert bw == pytest.approx(10 * 180 / 77, rel=1e-6)


def test_fixation_counts_agree_with_view():
    gray = np.zeros((192, 180), np.uint8)
    det = CountingDetector()
    plan = plan_fovea(180, 192, FoveaOptions(), 21, det.window)
    view = FovealView(gray, plan, det)
    allc = fixation_counts(plan, view.all_patch_counts(), 9)
    for col, row in [(0, 0), (10, 10), (20, 3)]:
        c, _ = view.look(col, row)
        assert np.array_equal(allc[row * 21 + col], c)


def test_restrict_sizes_limits_finer_patches():
    plan = plan_fovea(630, 420, FoveaOptions(restrict_sizes=True, size_overlap=1.0), 21, (20, 20))
    assert plan.max_face[0] == 0  # the whole image: no limit
    assert plan.max_face[1] == int(np.ceil(20 * 21 / 15))
    assert plan.max_face[3] == int(np.ceil(20 * 9 / 3))


def test_options_validate():
    with pytest.raises(ValueError):
        FoveaOptions(scales=(3, 9))
    with pytest.raises(ValueError):
        FoveaOptions(scales=(21, 14))
