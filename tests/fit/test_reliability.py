"""Expected calibration error: the reported face probability against the hit rate."""

import numpy as np

from service.fit.evaluate import Outcome, report
from service.fit.reliability import reliability


def test_perfectly_calibrated_probabilities_have_zero_error():
    p = np.repeat([0.15, 0.55, 0.95], 20)
    hits = np.concatenate([np.arange(20) < 3, np.arange(20) < 11, np.arange(20) < 19])
    ece, points = reliability(p, hits)
    assert ece < 1e-9 and [pt["n"] for pt in points] == [20, 20, 20]


def test_overconfident_probabilities_have_the_gap_as_error():
    ece, points = reliability(np.full(10, 0.99), np.arange(10) < 5)
    assert abs(ece - 0.49) < 1e-9 and points[0]["hit_rate"] == 0.5
    assert np.isnan(reliability(np.array([]), np.array([]))[0])


def test_evaluate_reports_ece_over_the_reported_faces():
    rows = [Outcome("a", "mipomdp", 10, 10, 1.0, 0.0, 1, 1.0, True, probability=0.9, face_hit=True),
            Outcome("b", "mipomdp", 10, 10, 1.0, 4.0, 1, 0.0, True, probability=0.9, face_hit=False),
            Outcome("c", "mipomdp", 10, 10, 1.0, 4.0, 1, 0.0, False)]
    m = report(rows, methods=("mipomdp",))["methods"]["mipomdp"]
    assert abs(m["ece"] - 0.4) < 1e-9 and m["reliability"][0]["n"] == 2
