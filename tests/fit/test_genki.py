"""Checks on the paper's own data; skipped, saying why, when ../shared/datasets is absent."""

from pathlib import Path

import numpy as np
import pytest

from service.eye.baseline import full_scan
from service.eye.grid import cell_distance
from service.eye.model import EyeModel, default_model_dir
from service.eye.results import SearchOptions
from service.eye.search import search
from service.fit.dataset import load_dataset, read_gray

GENKI = Path(__file__).resolve().parents[2].parent / "shared" / "datasets" / "genki_szsl"

pytestmark = [
    pytest.mark.genki,
    pytest.mark.skipif(not (GENKI / "labels.csv").is_file(), reason=f"GENKI-SZSL not found at {GENKI}"),
]


def test_labels_match_the_images():
    items = load_dataset(GENKI)
    assert len(items) == 3500
    for it in items[::350]:
        gray = read_gray(it.path)
        assert gray.shape == (it.height, it.width)
        assert 0 <= it.cx < it.width and 0 <= it.cy < it.height


def test_held_out_images_are_found_like_the_full_scan_finds_them():
    """Images of fold 0, searched with the model that never saw them."""
    fold = EyeModel.load(default_model_dir() / "folds" / "fold-0")
    held = set(fold.provenance["held_out"])
    items = [it for it in load_dataset(GENKI) if it.name in held][:40]
    det = fold.detector.build()
    eye, full = [], []
    for it in items:
        gray = read_gray(it.path)
        truth = it.cell(fold.grid_size)
        eye.append(cell_distance(search(gray, fold, det, SearchOptions()).map_cell, truth))
        full.append(cell_distance(full_scan(gray, fold, det).map_cell, truth))
    eye, full = np.array(eye), np.array(full)
    # most faces within 1.5 cells, and not far behind the full scan on the same images
    assert (eye <= 1.5).mean() >= 0.6
    assert (eye <= 1.5).mean() >= (full <= 1.5).mean() - 0.25
