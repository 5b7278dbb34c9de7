import json

import numpy as np
import pytest

from service.eye.kernel import RadialKernel
from service.eye.model import EyeModel, default_model_dir, untrained_model
from service.eye.results import SearchOptions
from service.eye.search import search
from tests.eye.conftest import synthetic_tables


def test_model_round_trips_through_save_and_load(tmp_path):
    m = untrained_model(synthetic_tables())
    m = m.with_kernel(RadialKernel.from_profile(21, lambda d: -d, {"kind": "test"}))
    m.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    assert meta["detector"]["cascade_sha256"]
    back = EyeModel.load(tmp_path / "m")
    assert np.array_equal(back.observation.tables, m.observation.tables)
    assert np.array_equal(back.kernel.weights, m.kernel.weights)
    assert back.kernel.provenance == {"kind": "test"}
    assert back.fovea == m.fovea and back.detector == m.detector
    assert back.version == m.version


def test_search_uses_the_models_kernel(bright_square_image, fake_detector):
    """A kernel that prefers far-away cells must change where the eye looks."""
    base = untrained_model(synthetic_tables())
    far = base.with_kernel(RadialKernel.from_profile(21, lambda d: 50.0 * d, {}))
    o = SearchOptions(max_fixations=3, stop_on_repeat=False)
    a = search(bright_square_image, base, fake_detector, o)
    b = search(bright_square_image, far, fake_detector, o)
    assert a.fixations[0].cell == (10, 10)  # a blur kernel starts at the centre
    assert b.fixations[0].cell in {(0, 0), (0, 20), (20, 0), (20, 20)}  # a ramp starts at a corner


def test_missing_model_folder_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="model.json"):
        EyeModel.load(tmp_path)


def test_default_model_is_shipped_and_consistent():
    m = EyeModel.load(default_model_dir())
    assert m.grid_size == 21 and m.observation.tables.shape == (2, 21, 21, 10)
    prov = m.provenance
    assert prov["n_images"] == 3500 and prov["dataset"] == "genki_szsl"
    assert prov["detector"]["scale_factor"] == 1.1 and prov["detector"]["min_neighbors"] == 0
    # a fitted table: at the fixation, a face gives more boxes on average than no face
    p = m.observation.probabilities
    counts = np.arange(p.shape[-1])
    assert (p[1, 0, 0] * counts).sum() > 3 * (p[0, 0, 0] * counts).sum()
    # and the face's boxes thin out with distance from the fovea (Fig. 12D)
    assert (p[1, 0, 0] * counts).sum() > (p[1, 10, 10] * counts).sum()


def test_the_answers_version_changes_with_the_kernel_or_calibration_not_the_provenance():
    """The tables' hash stays; the service's version also covers the policy and the
    calibration, so a new kernel on the same tables is a new version."""
    import dataclasses

    from service.eye.calibration import IsotonicCalibration

    m = untrained_model()
    other_kernel = m.with_kernel(RadialKernel(m.grid_size, m.kernel.weights * 2.0))
    calibrated = dataclasses.replace(m, calibration=IsotonicCalibration((0.0, 1.0), (0.2, 0.8)))
    relabelled = dataclasses.replace(m, provenance={"command": "something else"})
    assert other_kernel.version == calibrated.version == m.version
    assert len({m.answers_version, other_kernel.answers_version, calibrated.answers_version}) == 3
    assert relabelled.answers_version == m.answers_version
