"""Options and results of one search: the engine's contract with the CLI, API and benchmarks."""

from __future__ import annotations

from dataclasses import dataclass, field

from .grid import Rect

POLICIES = ("kernel", "map", "random", "center")
"""Fixation policies: the convolutional policy with the model's kernel, fixate-MAP
("fixate target"), random, center."""
FALLBACKS = ("none", "full")
"""What a foveated search that found no face does: answer that, or scan the whole image."""
MIPOMDP = "mipomdp"
"""The foveated search (Section V-F)."""
FULL = "full"
"""The full-image baseline: the same detector over the whole image."""
METHODS = (MIPOMDP, FULL)
"""Every search method."""


def check_method(method: str) -> str:
    """``method`` if it is one of :data:`METHODS`; ``ValueError`` otherwise."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return method


@dataclass(frozen=True)
class SearchOptions:
    """How one MI-POMDP search runs.

    Parameters
    ----------
    policy : {"kernel", "map", "random", "center"}
        Fixation policy (see :mod:`service.eye.policies`).
    sample : bool
        With ``policy="kernel"``: sample from the softmax of eq. 19 instead of the argmax.
    stop_on_repeat : bool
        The paper's stop rule: stop at the first fixation the policy repeats.
    inhibit_return : bool
        Never fixate a cell twice: the policy picks its best unvisited cell (then only the
        other stop rules end the search). Not in the paper.
    confidence : float, optional
        Stop once the largest posterior (a face cell or "no face") reaches this.
    max_fixations : int
        Hard cap on fixations per face.
    deadline_ms : float, optional
        Stop after this much wall time; the answer is the belief so far.
    max_faces : int
        Keep searching after a face is found, with its cells suppressed, until "no face"
        wins or this many faces are found.
    no_face_prior : float, optional
        Prior probability of "no face in the image"; ``None`` uses the model's.
    fallback : {"none", "full"}
        What to do when the foveated search ends with "no face": ``"none"`` answers
        that; ``"full"`` then scans the whole image with the same detector (the baseline)
        and answers with what it finds -- slower on face-free images, as accurate as the
        full scan on faces too small for the fovea's coarse patches.
    fallback_score : float
        With ``fallback="full"``: also scan when the first face found has no box scoring at
        least this in its cell (:attr:`Face.score`), a face the eye believes in on weak
        detections only. 0: only when no face is found. Meant for a detector that scores its
        boxes (the CNN's); the cascade's boxes all score 1.
    fallback_probability : float
        With ``fallback="full"``: also scan when the first face found has a probability
        (:attr:`Face.probability`) under this: a face the eye itself believes in weakly. 0:
        only when no face is found (or by ``fallback_score``).
    fallback_scale : float
        With ``fallback="full"``: the scan runs on the image resized by this factor
        (:func:`~service.eye.baseline.full_scan`'s ``scale``); 1: every pixel.
    refine : bool
        Foveal refinement (not in the paper): once the search has found a face, take one
        more look at it -- a square 1.5 times its size around it at the finest resolution
        the image offers (capped at the fovea's ``max_patch``) -- and answer with that
        look's best box and its cell. The belief decides *where*; the sharp look measures
        *exactly where*, which coarse glimpses cannot (a CNN's box centre moves with the
        resolution). A search-time choice: the fitted model is the same with or without.
    seed : int, optional
        Seed for random / sampled policies.
    trace : bool
        Record a per-fixation trace.
    belief : bool
        With ``trace``: record in each fixation the posterior over the face cells after its
        update (eq. 20; an (n, n) map, rows of columns), e.g. to draw it as a heat map.
    """

    policy: str = "kernel"
    sample: bool = False
    stop_on_repeat: bool = True
    inhibit_return: bool = False
    confidence: float | None = None
    max_fixations: int = 32
    deadline_ms: float | None = None
    max_faces: int = 1
    no_face_prior: float | None = None
    fallback: str = "none"
    fallback_score: float = 0.0
    fallback_probability: float = 0.0
    fallback_scale: float = 1.0
    refine: bool = False
    seed: int | None = None
    trace: bool = True
    belief: bool = False

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {self.policy!r}")
        if self.max_fixations < 1:
            raise ValueError("max_fixations must be >= 1")
        if self.max_faces < 1:
            raise ValueError("max_faces must be >= 1")
        if self.confidence is not None and not 0.0 < self.confidence <= 1.0:
            raise ValueError("confidence must be in (0, 1]")
        if self.deadline_ms is not None and self.deadline_ms <= 0:
            raise ValueError("deadline_ms must be > 0")
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {FALLBACKS}, got {self.fallback!r}")
        if self.no_face_prior is not None and not 0.0 <= self.no_face_prior < 1.0:
            raise ValueError("no_face_prior must be in [0, 1)")
        if not 0.0 <= self.fallback_score <= 1.0:
            raise ValueError("fallback_score must be in [0, 1]")
        if not 0.0 <= self.fallback_probability <= 1.0:
            raise ValueError("fallback_probability must be in [0, 1]")
        if not 0.0 < self.fallback_scale <= 1.0:
            raise ValueError("fallback_scale must be in (0, 1]")


@dataclass(frozen=True)
class Patch:
    """One image patch of a fixation: its pixel rectangle, its side in grid cells and the
    size ``(w, h)`` it was rendered at for the detector ((0, 0) = not recorded)."""

    rect: Rect
    cells: int
    size: tuple[int, int] = (0, 0)


@dataclass(frozen=True)
class Fixation:
    """One step of the trace.

    Attributes
    ----------
    index : int
        0-based fixation number within the search.
    cell : (col, row)
        The fixated cell.
    center : (x, y)
        Its pixel centre.
    patches : tuple of Patch
        The concentric patches looked through (largest first).
    detections : int
        Raw detector boxes in this fixation's patches.
    max_probability : float
        Largest posterior over face cells and "no face" after the update.
    entropy : float
        Entropy of the belief (nats) after the update.
    ms : float
        Wall time since the search began, at the end of this fixation.
    belief : tuple of tuple of float
        The posterior of each face cell after the update, ``belief[row][col]`` (n x n;
        sums to 1 - P(no face)); empty unless ``SearchOptions.belief``.
    """

    index: int
    cell: tuple[int, int]
    center: tuple[float, float]
    patches: tuple[Patch, ...]
    detections: int
    max_probability: float
    entropy: float
    ms: float
    belief: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True)
class Face:
    """A found face: box and centre in image pixels, grid cell, and the probability that it
    is a real face at that place (:mod:`service.eye.calibration`)."""

    box: Rect
    center: tuple[float, float]
    cell: tuple[int, int]
    probability: float
    raw_probability: float = float("nan")
    """The eye's own probability before calibration (the belief's mass at the place); NaN
    for the full scan's faces."""
    round: int = 1
    """The search round that found it: 1 for the first face, k for the k-th of ``max_faces``
    (found after the earlier faces' cells were ruled out)."""
    score: float = float("nan")
    """The best detector score among the boxes whose centres lie in its cell (the cascade's
    raw boxes all score 1): for the eye's faces among the boxes its looks saw, 0 when none
    lies in the cell (the belief put the face there from boxes nearby). NaN: not known."""


@dataclass(frozen=True)
class SearchResult:
    """The outcome of one search (MI-POMDP or the full-image baseline).

    Attributes
    ----------
    method : {"mipomdp", "full"}
    image_size : (width, height)
    faces : tuple of Face
        Empty when "no face" wins.
    map_cell : (col, row)
        The most probable face cell of the first search, whether or not "no face" won
        (what the paper's grid error is measured on).
    map_probability : float
        Posterior of ``map_cell``.
    place_probability : float
        The raw probability of a face at ``map_cell``'s place (the belief's mass within
        :data:`~service.eye.calibration.PLACE_RADIUS` cells of it), before any calibration:
        what a calibration is fitted on. NaN for the full scan.
    no_face_probability : float
        Posterior of "no face" at the end of the first search.
    entropy : float
        Entropy of the final belief, nats.
    fixations : tuple of Fixation
        The trace (empty for the baseline or with ``trace=False``).
    n_fixations : int
        Fixations made, counted even without a trace.
    search_ms : float
        Wall time of the search, including cropping, resizing, detection, inference, control.
    detector_pixels : int
        Pixels the detector was run on (patches after shrinking, or the whole image).
    fallback : bool
        The foveated search found no face (or only a weak one: ``fallback_score``,
        ``fallback_probability``) and the full-image scan answered instead
        (``SearchOptions.fallback="full"``); ``map_cell`` and ``faces`` are then the scan's.
    eye_faces : tuple of Face
        With ``fallback``: the faces the foveated search itself had found before the scan
        (empty when it found none).
    """

    method: str
    image_size: tuple[int, int]
    faces: tuple[Face, ...]
    map_cell: tuple[int, int]
    map_probability: float
    no_face_probability: float
    entropy: float
    fixations: tuple[Fixation, ...] = field(default=())
    n_fixations: int = 0
    search_ms: float = 0.0
    detector_pixels: int = 0
    fallback: bool = False
    place_probability: float = float("nan")
    eye_faces: tuple[Face, ...] = ()
