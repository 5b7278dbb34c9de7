"""FPOC shapes (Section III, IV-G)."""

import numpy as np
import pytest

from service.sim.fpoc import (
    CameraFPOC,
    ExponentialFPOC,
    HumanFPOC,
    discriminability_matrix,
    eccentricity_matrix,
    make_fpoc,
)

E = np.linspace(0.0, 10.0, 201)


def test_human_is_flat_near_fixation_then_falls_to_a_small_tail():
    f = HumanFPOC()
    d = f(E)
    assert d[0] == pytest.approx(3.5)
    assert np.all(np.diff(d) <= 1e-12)  # monotone non-increasing
    # flat near the fovea: the first half cell loses < 10 %; then it falls over a few cells
    assert f(0.5) > 0.9 * f(0.0)
    assert f(3.0) < 0.35 * f(0.0)
    # Najemnik & Geisler: d' ~ 0.5 at ~8 degrees
    assert f(8.0 / f.deg_per_cell) == pytest.approx(0.5, abs=0.1)
    assert d[-1] > 0.2


def test_exponential_falls_sharper_but_has_a_higher_periphery_than_human():
    h, x = HumanFPOC(), ExponentialFPOC()
    assert x(0.0) == pytest.approx(h(0.0))
    assert x(1.0) < 0.6 * h(1.0)          # sharp initial fall-off
    far = np.arange(5.0, 10.0)
    assert np.all(x(far) > h(far))        # slightly higher acuity in the periphery
    assert np.all(x(far) < h(far) + 0.5)


def test_camera_is_a_step():
    c = CameraFPOC(d_in=2.0, radius=2.5)
    assert np.all(c(np.array([0.0, 1.0, 2.0, np.sqrt(6.0)])) == 2.0)
    assert np.all(c(np.array([np.sqrt(7.0), 3.0, 9.0])) == 0.0)


def test_matrices_are_symmetric_and_use_euclidean_distance():
    e = eccentricity_matrix(3)
    assert e.shape == (9, 9)
    assert e[0, 8] == pytest.approx(np.sqrt(8.0))
    assert e[4, 1] == pytest.approx(1.0)
    D = discriminability_matrix(5, HumanFPOC())
    np.testing.assert_allclose(D, D.T)
    np.testing.assert_allclose(np.diag(D), HumanFPOC().d0)


def test_make_fpoc_and_overrides():
    assert make_fpoc("camera", radius=1.0).radius == 1.0
    assert make_fpoc("exponential").name == "exponential"
    with pytest.raises(ValueError):
        make_fpoc("nope")
