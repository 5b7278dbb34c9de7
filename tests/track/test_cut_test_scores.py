import json

from tests.scripts import load_script
from tests.track.test_evaluation import write_square_clip


def test_every_score_is_fitted_on_the_labelled_cuts(tmp_path):
    (tmp_path / "clips.json").write_text("{}")
    write_square_clip(tmp_path, "clip0001", [(40 + 5 * t, 150) for t in range(6)] + [(150, 30)] * 4, cut_at=6)
    out = tmp_path / "scores.json"
    assert load_script("cut_test_scores").main(["--data", str(tmp_path), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["transitions"] == 9 and result["labelled_cuts"] == 1
    mod = load_script("cut_test_scores")
    for name in ("histogram 128x72, 32 bins", mod.TRACKER):
        hist = result["scores"][name]
        assert hist["errors"] == 0 and hist["min_at_cut"] > hist["max_without_cut"]  # the background level changes at the cut
    assert set(result["scores"]) >= {mod.OLD, "histogram 64x36, 32 bins, previous frame at 1/8"}
