"""The models in models/ load and have the geometry their documentation promises."""

from pathlib import Path

import pytest

from service.eye.cnn import CNN_MIN_FACE
from service.eye.backends import BACKENDS
from service.eye.model import EyeModel, default_model_dir

MODELS = Path(__file__).resolve().parents[2] / "models"
CNN_WINDOW = (CNN_MIN_FACE, CNN_MIN_FACE)


@pytest.mark.parametrize("name", ["genki-haar", "genki-cnn", "scenes-haar", "scenes-cnn", "scenes12mp-cnn"])
def test_shipped_model_loads_with_matching_tables(name):
    m = EyeModel.load(MODELS / name)
    assert m.observation.n_symbols == m.fovea.n_symbols
    assert m.provenance.get("command", "").startswith("digital-eye fit")


def test_default_model_per_backend():
    for backend, spec in BACKENDS.items():
        m = EyeModel.load(default_model_dir(backend))
        assert m.detector.name == backend and m.name == spec.default_model


def test_cnn_models_use_the_confidence_alphabet_and_bounded_glimpses():
    for name in ("genki-cnn", "scenes-cnn", "scenes12mp-cnn"):
        m = EyeModel.load(MODELS / name)
        assert m.fovea.confidence_bins == (0.2, 0.5, 0.8) and m.fovea.n_symbols == 10
        assert m.fovea.max_patch is not None


def test_the_12mp_model_decodes_at_one_eighth_and_stays_small():
    m = EyeModel.load(MODELS / "scenes12mp-cnn")
    plan = m.plan(4000, 3000, CNN_WINDOW)
    assert plan.reduction == 8
    assert sum(w * h for w, h in plan.sizes) <= 3 * 256 * 192
    assert CNN_WINDOW[0] * plan.shrink[-1] <= m.fovea.min_face_px + 1e-6  # finds faces of min_face_px


def test_the_scene_cnn_model_is_one_glimpse_at_1080p():
    m = EyeModel.load(MODELS / "scenes-cnn")
    plan = m.plan(1920, 1080, CNN_WINDOW)
    assert plan.scales == (21,) and plan.sizes == ((800, 450),) and plan.reduction == 2
