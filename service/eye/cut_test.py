"""The tracker's scene-cut test: how different two frames' grey levels are.

A cut switches to another picture; a pan or zoom over one scene does not. The test keeps,
per frame, the grey-level histogram of a small area-averaged thumbnail
(:func:`cut_signature`) and scores two frames by the Bhattacharyya distance of their
histograms (:func:`cut_score`). A histogram hardly changes when the camera moves over a
scene, and hardly depends on the resolution the frame was decoded at. Chosen in the sixth
session on the 16 training clips, where the mean absolute difference of 32x18 thumbnails
used before missed 6 of the 32 cuts (docs/tracking.md, "The cut test").
"""

from __future__ import annotations

import cv2
import numpy as np

CUT_THUMBNAIL = (128, 72)
"""Size ``(w, h)`` of the thumbnail whose grey-level histogram the cut test compares."""
CUT_BINS = 32
"""Bins of that histogram (8 grey levels each)."""
CUT_OVERSAMPLING = 2
"""The thumbnail averages at least this many (sub)sampled pixels per side of each of its pixels."""
CUT_SCORE = "bhattacharyya-histogram-128x72-32"
"""The name of the cut test's score, recorded beside a fitted ``cut_threshold`` (a threshold
fitted for another score, such as the thumbnail difference before the sixth session, means
nothing for this one)."""


def cut_signature(gray: np.ndarray) -> np.ndarray:
    """(32,) float32: what the cut test keeps of a frame (any resolution): the grey-level
    histogram, summing to 1, of its 128x72 area-averaged thumbnail.

    The frame is first subsampled (centred) by the largest stride that leaves at least
    :data:`CUT_OVERSAMPLING` pixels per thumbnail pixel and side (5 at 720p), so it costs
    a small fraction of a millisecond. A histogram does not change when the camera pans or
    zooms over one scene, and it barely depends on the resolution the frame was decoded at
    (docs/tracking.md, "The cut test").
    """
    h, w = gray.shape
    stride = max(1, min(h // (CUT_OVERSAMPLING * CUT_THUMBNAIL[1]), w // (CUT_OVERSAMPLING * CUT_THUMBNAIL[0])))
    o = stride // 2  # centred samples: no half-stride shift of the picture
    small = np.ascontiguousarray(gray[o::stride, o::stride]) if stride > 1 else gray
    return grey_histogram(small, CUT_THUMBNAIL, CUT_BINS)


def grey_histogram(gray: np.ndarray, size: tuple[int, int], bins: int) -> np.ndarray:
    """(bins,) float32: the grey-level histogram, summing to 1, of ``gray`` (H, W) uint8
    area-averaged to ``size`` ``(w, h)``."""
    thumb = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    hist = cv2.calcHist([thumb], [0], None, [bins], [0, 256]).ravel()
    return (hist / hist.sum()).astype(np.float32)


def cut_score(a: np.ndarray, b: np.ndarray) -> float:
    """The cut test's score of two frames' :func:`cut_signature`: the Bhattacharyya distance
    of their histograms, 0 for the same grey levels, 1 for none in common."""
    return float(cv2.compareHist(a, b, cv2.HISTCMP_BHATTACHARYYA))


CUT_THRESHOLD = 0.1427
"""The default :attr:`~service.eye.track_search.TrackerOptions.cut_threshold`: the score
above which a frame is a cut, fitted to the 16 training clips' labelled cuts by
``select-dynamics`` (docs/results/track_dynamics_cnn_cuts.json: no error in 944
transitions; the largest score without a cut 0.096, the smallest at a cut 0.190)."""
