import numpy as np
import pytest

from service.eye.fovea import FoveaOptions, plan_fovea
from service.eye.foveal_view import FovealView, fixation_symbols
from tests.fakes import BoxDetector


class CountingDetector(BoxDetector):
    """A fake detector: one box in the middle of every patch, counting calls."""

    def __init__(self):
        self.calls = 0
        self.shapes = []

    def boxes(self, gray, min_size=0, max_size=0):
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
    counts = view.all_patch_looks()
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
    allc = fixation_symbols(plan, view.all_patch_looks(), 9)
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


def test_bounded_rule_caps_every_rendered_patch():
    fov = FoveaOptions(max_patch=(320, 240), min_face_px=24, restrict_sizes=True)
    for w, h in [(1920, 1080), (4000, 3000), (3000, 4000), (640, 480)]:
        plan = plan_fovea(w, h, fov, 21, (10, 10))
        long_, short = (320, 240) if w >= h else (240, 320)
        for (rw, rh), f in zip(plan.sizes, plan.shrink):
            assert rw <= long_ + 1 and rh <= short + 1
            assert f >= 24 / 10 - 1e-9  # never finer than a 24 px face needs
        # the finest scale kept resolves 24 px, or it is the finest there is
        assert 10 * plan.shrink[-1] <= 24 + 1e-6 or plan.scales[-1] == 3


def test_bounded_rule_at_1080p_keeps_the_paper_scales_and_stops_when_resolved():
    plan = plan_fovea(1920, 1080, FoveaOptions(max_patch=(320, 240), min_face_px=24), 21, (10, 10))
    assert plan.scales == (21, 15, 9, 3)
    assert plan.sizes[0] == (320, 180)
    assert plan.shrink[-1] == pytest.approx(2.4)  # min_face / window: a 24 px face at 10 px
    assert plan.reduction == 2  # every patch is shrunk >= 2x: decode JPEG at 1/2
    # a small image needs one glimpse: the whole image already shows a 16 px face at 10 px
    small = plan_fovea(180, 192, FoveaOptions(max_patch=(320, 240), min_face_px=16), 21, (10, 10))
    assert small.scales == (21,)
    assert small.sizes == ((112, 120),)


def test_bounded_rule_cost_is_near_constant_as_images_grow():
    fov = FoveaOptions(max_patch=(320, 240), min_face_px=24)
    px = []
    for w, h in [(1920, 1080), (4000, 3000), (8000, 6000)]:
        plan = plan_fovea(w, h, fov, 21, (10, 10))
        px.append(sum(rw * rh for rw, rh in plan.sizes))
    assert max(px) <= 4 * 320 * 240
    assert max(px) / min(px) < 2.0


def test_reduced_image_crops_map_full_resolution_rects():
    from service.eye.grid import Rect
    from service.eye.images import ReducedImage

    full = (np.arange(400 * 600) % 251).astype(np.uint8).reshape(400, 600)
    red = ReducedImage(full[::4, ::4].copy(), 4, 600, 400)
    crop = red.crop(Rect(100, 40, 200, 120))
    assert crop.shape == (30, 50)
    assert np.array_equal(crop, full[40:160:4, 100:300:4])


def test_view_on_a_reduced_image_reports_full_resolution_boxes():
    from service.eye.images import ReducedImage

    gray = np.zeros((1080, 1920), np.uint8)
    det = CountingDetector()
    plan = plan_fovea(1920, 1080, FoveaOptions(max_patch=(320, 240), min_face_px=48), 21, det.window)
    full = FovealView(gray, plan, det)
    half = FovealView(ReducedImage(gray[::2, ::2].copy(), 2, 1920, 1080), plan, det)
    a, la = full.look(10, 10)
    b, lb = half.look(10, 10)
    assert np.array_equal(a, b)
    for x, y in zip(la, lb):
        assert np.allclose(x.boxes, y.boxes)
        assert x.patch == y.patch and x.patch.size == plan.sizes[la.index(x)]
