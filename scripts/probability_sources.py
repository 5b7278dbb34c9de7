"""Which score could become a calibrated face probability? A diagnostic (issue 10, item 4).

    OMP_NUM_THREADS=1 python scripts/probability_sources.py --data ../shared/datasets/genki_szsl --model models/genki-haar --json OUT

Every held-out image of each fold (and its face-free crop, never a hit) is searched by that
fold's model, with the model's own kernel and stop rules; the belief after the search gives
three scores of the most probable cell:

- ``p_cell``: its posterior (what ``faces[].probability`` reports today);
- ``p_near``: the posterior mass within the hit radius (1.5 cells) of it -- the probability,
  under the model, of the event the ECE scores ("a hit within 1.5 cells");
- ``p_face``: 1 - P(no face).

For each score it reports the ECE of the faces the search reports (10 bins, as
``evaluate``), and of three maps fitted, for fold k, on the pairs of the *other* folds
(cross-fitting; the other folds' models saw fold k's images when their tables were fitted,
so this is a diagnostic of what a map can do, not a clean held-out result): Platt scaling
and isotonic regression (``calibrate-probability --map``), and 10-bin histogram binning
(which shares the ECE's bins, so it flatters itself on this score). With a map, a face is reported
when the mapped score is >= 0.5. ``saturated`` is the share of pairs whose score is within
1e-6 of 1, where the log-odds that Platt scaling reads are clipped. Not a benchmark: no
time is measured.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.commandline import command_line  # noqa: E402
from service.eye.grid import Grid, cell_distance  # noqa: E402
from service.eye.model import EyeModel  # noqa: E402
from service.eye.results import SearchOptions  # noqa: E402
from service.eye.search import search  # noqa: E402
from service.fit.dataset import load_dataset, read_gray  # noqa: E402
from service.fit.evaluate import HIT_RADIUS, face_free_crop  # noqa: E402
from service.fit.folds import fold_folder, held_out_names  # noqa: E402
from service.fit.probability import fit_isotonic, fit_platt  # noqa: E402
from service.fit.reliability import ECE_BINS, reliability  # noqa: E402

SCORES = ("p_cell", "p_near", "p_face")
SATURATED = 1e-6


def scores_of(gray: np.ndarray, model: EyeModel, detector, truth: tuple[float, float] | None) -> dict:
    """One search's three scores, whether it reported a face and whether its MAP cell is a hit."""
    res = search(gray, model, detector, SearchOptions(trace=False))
    h, w = gray.shape
    hit = truth is not None and cell_distance(res.map_cell, Grid(w, h, model.grid_size).cell_of(*truth)) <= HIT_RADIUS
    return {"p_cell": res.map_probability, "p_near": res.place_probability, "p_face": 1.0 - res.no_face_probability,
            "reported": bool(res.faces), "hit": bool(hit), "face": truth is not None}


def binning(p: np.ndarray, hits: np.ndarray):
    """10-bin histogram binning fitted on ``(p, hits)``: each bin maps to its hit rate."""
    which = np.minimum((p * ECE_BINS).astype(int), ECE_BINS - 1)
    rate = np.array([hits[which == b].mean() if (which == b).any() else (b + 0.5) / ECE_BINS for b in range(ECE_BINS)])
    return lambda q: rate[np.minimum((q * ECE_BINS).astype(int), ECE_BINS - 1)]


def summary(rows: list[dict]) -> dict:
    fold = np.array([r["fold"] for r in rows])
    hit = np.array([r["hit"] for r in rows])
    face = np.array([r["face"] for r in rows])
    reported = np.array([r["reported"] for r in rows])
    out: dict = {"pairs": len(rows), "face_images": int(face.sum()), "face_free_crops": int((~face).sum())}
    for s in SCORES:
        p = np.array([r[s] for r in rows])
        ece, _ = reliability(p[reported], hit[reported])
        entry = {"saturated": float((p >= 1 - SATURATED).mean()), "uncalibrated_ece": ece}
        maps = (("platt", lambda a, b: np.vectorize(fit_platt(a, b).__call__)),
                ("isotonic", lambda a, b: np.vectorize(fit_isotonic(a, b).__call__)), ("binning", binning))
        for name, fit in maps:
            mapped = np.empty_like(p)
            for k in np.unique(fold):
                mapped[fold == k] = fit(p[fold != k], hit[fold != k])(p[fold == k])
            rep = mapped >= 0.5
            ece, points = reliability(mapped[rep], hit[rep])
            entry[name] = {"ece": ece, "face_reported": float(rep[face].mean()),
                           "face_free_false_positives": float(rep[~face].mean()), "reliability": points}
        out[s] = entry
    out["uncalibrated_decision"] = {"face_reported": float(reported[face].mean()),
                                    "face_free_false_positives": float(reported[~face].mean())}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--model", required=True, help="a model folder with folds/fold-k")
    p.add_argument("--folds", type=int, default=7)
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    items = load_dataset(args.data)
    rows = []
    for k in range(args.folds):
        model = EyeModel.load(fold_folder(Path(args.model), k))
        detector = model.detector.build()
        held = held_out_names(model)
        for it in tqdm([it for it in items if it.name in held], desc=f"fold {k}", unit="img"):
            gray = read_gray(it.path)
            rows.append({"fold": k, **scores_of(gray, model, detector, (it.cx, it.cy))})
            crop = face_free_crop(gray, it.box)
            if crop is not None and min(crop.shape) >= model.grid_size:
                rows.append({"fold": k, **scores_of(crop, model, detector, None)})
    out = {"command": command_line(program="python scripts/probability_sources.py"), **summary(rows)}
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps({s: {k: v for k, v in out[s].items() if k in ("saturated", "uncalibrated_ece")}
                      | {m: {k: round(v, 3) for k, v in out[s][m].items() if k != "reliability"} for m in ("platt", "isotonic", "binning")}
                      for s in SCORES}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
