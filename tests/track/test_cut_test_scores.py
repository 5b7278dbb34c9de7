import importlib.util
import json
from pathlib import Path

from tests.track.test_evaluation import write_square_clip

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "cut_test_scores.py"


def load_script():
    spec = importlib.util.spec_from_file_location("cut_test_scores", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_score_is_fitted_on_the_labelled_cuts(tmp_path):
    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(6)] + [(150, 30)] * 4, cut_at=6)
    out = tmp_path / "scores.json"
    assert load_script().main(["--data", str(tmp_path), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["transitions"] == 9 and result["labelled_cuts"] == 1
    mod = load_script()
    for name in ("histogram 128x72, 32 bins", mod.TRACKER):
        hist = result["scores"][name]
        assert hist["errors"] == 0 and hist["min_at_cut"] > hist["max_without_cut"]  # the background level changes at the cut
    assert set(result["scores"]) >= {mod.OLD, "histogram 64x36, 32 bins, previous frame at 1/8"}
