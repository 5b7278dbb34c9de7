import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.scripts import load_script

MODEL = Path(__file__).resolve().parents[2] / "models" / "genki-haar"


def test_both_passes_answer_every_frame(tmp_path):
    for i in range(4):
        img = np.zeros((120, 160), np.uint8)
        img[40 + i:60 + i, 50:70] = 255
        cv2.imwrite(str(tmp_path / f"frame{i:05d}.jpg"), img)
    out = tmp_path / "pacing.json"
    assert load_script("track_pacing").main(["--frames", str(tmp_path), "--model", str(MODEL), "--fps", "200", "--repeats", "1",
                               "--rounds", "1", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    (r,) = res["rounds"]
    for name in ("back_to_back", "paced"):
        assert sum(m["frames"] for m in r[name].values()) == 4
    assert res["fps"] == 200 and res["command"].startswith("python scripts/track_pacing.py")


def test_a_folder_without_frames_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        load_script("track_pacing").main(["--frames", str(tmp_path), "--model", str(MODEL), "--json", str(tmp_path / "x.json")])
