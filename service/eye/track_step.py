"""What :meth:`~service.eye.tracking.FaceTracker.step` answers for one frame."""

from __future__ import annotations

from dataclasses import dataclass

from .results import SearchResult
from .tracks import TrackedFace

__all__ = ["MODES", "TrackStep"]

MODES = ("acquire", "track", "reacquire", "predict")
"""What a frame's step did: a whole-frame search (first frame, after a cut or with no face
followed), tracking looks (with ``max_faces`` > 1 now and then a discovery search too),
tracking looks that lost the face and then a whole-frame search, or no look at all (the
faces moved on by the prediction, ``look_every``)."""


@dataclass(frozen=True)
class TrackStep:
    """One frame followed.

    Attributes
    ----------
    faces : tuple of TrackedFace
    mode : {"acquire", "track", "reacquire", "predict"}
    cut : bool
        The cut test fired on this frame.
    result : SearchResult
        The last search of the frame (``map_cell`` is its MAP cell); on a ``"predict"``
        frame the last searched frame's, with the moved faces and no fixation.
    n_fixations : int
        Fixations of every search of the frame.
    detector_pixels : int
    ms : float
        Wall time of the step (cut test, prediction, searches, identities).
    elapsed : int
        Frames since the belief was last updated (1 + the frames :meth:`FaceTracker.skip`
        was told of, and on a searched frame the ``"predict"`` frames before it): the
        prediction steps applied (on a ``"predict"`` frame: how far the faces were moved on).
    """

    faces: tuple[TrackedFace, ...]
    mode: str
    cut: bool
    result: SearchResult
    n_fixations: int
    detector_pixels: int
    ms: float
    elapsed: int = 1
