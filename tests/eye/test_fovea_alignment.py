"""Patches rendered for a detector that pads its input (``FoveaOptions.input_multiple``)."""

import pytest

from service.eye.fovea import FoveaOptions, aligned_shrink, padded, plan_fovea

SIZES = [(180, 192), (480, 360), (640, 480), (1280, 720), (1920, 1080), (3000, 4000), (972, 477), (104, 120)]


def _padded_area(size, m=32):
    return padded(size[0], m) * padded(size[1], m)


def test_padded_rounds_up():
    assert [padded(s, 32) for s in (1, 32, 33, 300, 320)] == [32, 32, 64, 320, 320]


def test_without_padding_the_tolerance_changes_nothing():
    for w, h in SIZES:
        plain = plan_fovea(w, h, FoveaOptions(max_patch=(320, 240), min_face_px=16), 21, (10, 10))
        tolerant = plan_fovea(w, h, FoveaOptions(max_patch=(320, 240), min_face_px=16, align_tolerance=0.2), 21, (10, 10))
        assert plain == tolerant


@pytest.mark.parametrize("tolerance", [0.0, 0.07])
def test_aligned_plans_keep_the_scales_and_never_cost_more(tolerance):
    base = FoveaOptions(max_patch=(320, 240), min_face_px=16, restrict_sizes=True)
    aligned = FoveaOptions(max_patch=(320, 240), min_face_px=16, restrict_sizes=True, input_multiple=32,
                           align_tolerance=tolerance)
    for w, h in SIZES:
        a, b = plan_fovea(w, h, base, 21, (10, 10)), plan_fovea(w, h, aligned, 21, (10, 10))
        assert a.scales == b.scales
        for sa, sb, fa, fb in zip(a.sizes, b.sizes, a.shrink, b.shrink):
            assert _padded_area(sb) <= _padded_area(sa)
            long_, short = (320, 240) if w >= h else (240, 320)
            assert sb[0] <= padded(long_, 32) and sb[1] <= padded(short, 32)  # the cap, rounded up to the padding
            assert 1.0 <= fb <= fa * (1 + tolerance) + 1e-9
            if tolerance == 0.0:
                assert fb <= fa + 1e-9  # the same cost, never coarser


def test_the_padding_becomes_resolution():
    # GENKI's 480x360 at 1.6: 300x225 is padded to 320x256; 1.5 renders 320x240 in the same padded size
    assert aligned_shrink(480, 360, 1.6, 32) == (1.5, (320, 240))
    # its common 180x192 at 1.6: 112x120, padded 128x128 -> 1.5, 120x128
    assert aligned_shrink(180, 192, 1.6, 32) == (1.5, (120, 128))
    # a 720p frame at 2.4: 533x300 (padded 544x320) -> 544x306
    f, size = aligned_shrink(1280, 720, 2.4, 32)
    assert size == (544, 306) and f == pytest.approx(1280 / 544)


def test_a_tolerance_reaches_a_smaller_padded_size():
    # a 5-cell tracking window of a 720p frame (305x171 px) at 1.5: 203x114, padded 224x128
    f, size = aligned_shrink(305, 171, 1.5, 32, tolerance=0.07, min_side=10)
    assert size == (192, 107) and _padded_area(size) == 192 * 128
    assert f == pytest.approx(305 / 192) and f <= 1.5 * 1.07
    # 3 % is not enough to reach 192 px (1.589 / 1.5 = 1.059): then the padding is spent on resolution
    f3, size3 = aligned_shrink(305, 171, 1.5, 32, tolerance=0.03, min_side=10)
    assert _padded_area(size3) == 224 * 128 and f3 < 1.5


def test_never_upsampled_nor_below_the_window():
    assert aligned_shrink(100, 60, 1.0, 32) == (1.0, (100, 60))
    f, (w, h) = aligned_shrink(40, 30, 1.2, 32, tolerance=0.5, min_side=20)
    assert min(w, h) >= 20 and f >= 1.0


def test_options_are_checked_and_stored():
    with pytest.raises(ValueError, match="input_multiple"):
        FoveaOptions(input_multiple=0)
    with pytest.raises(ValueError, match="align_tolerance"):
        FoveaOptions(align_tolerance=-0.1)
    fov = FoveaOptions(max_patch=(320, 240), input_multiple=32, align_tolerance=0.05)
    assert FoveaOptions.from_dict(fov.to_dict()) == fov
