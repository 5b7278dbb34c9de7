"""The original toolbox's face tracker, as an anchor for :class:`~service.eye.tracking.FaceTracker`.

The NMPT toolbox's ``FoveatedFaceTracker`` example calls ``MIPOMDP::searchNewFrame`` once per
video frame. That is, per frame:

1. the belief's forward dynamics (``runForwardBeliefDynamics``): a constant 0.001 is added
   to every cell's probability, then the map is smoothed by a 5x5 Gaussian of sigma 0.25
   cells;
2. one fixation of the whole fovea at the policy's choice for that belief, the belief
   multiplied by the observation model's likelihood (eq. 19) and normalised;
3. the answer is the most probable cell (``getMostLikelyTargetLocation``), every frame.

The belief is over the face cells only: the toolbox has no "no face" hypothesis, so it
reports a location on every frame, face or not, and has no cut detection (its example
resets the prior on a key press).

Here the same scheme runs with this project's model, detector and policy, so that a
comparison with the tracker isolates the tracking scheme. The prediction of step 1 is
:class:`~service.eye.dynamics.Dynamics` with no "no face" mass: adding ``c`` to each of the
``n * n`` cells of a normalised map and renormalising is a leak of ``c n^2 / (1 + c n^2)``
to the uniform map (0.306 on the 21x21 grid); the smoothing is a Gaussian step of 0.25 cells
(its 5x5 truncation differs from the untruncated step by less than 1e-6 of the mass; at
the grid's borders OpenCV's smoothing reflects the map where the step keeps the mass on
the border side, a difference of about 3e-4 of a border cell's mass).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .detectors import Detector
from .dynamics import Dynamics, PriorBelief, posterior_state
from .fovea import FoveaPlan
from .grid import Grid
from .images import ReducedImage
from .model import EyeModel
from .results import Face, SearchOptions, SearchResult
from .search import search

TOOLBOX_CELL_LEAK = 0.001
"""``runForwardBeliefDynamics``: the probability added to every cell before smoothing."""
TOOLBOX_SIGMA = 0.25
"""``runForwardBeliefDynamics``: the Gaussian smoothing's sigma, in cells."""


def toolbox_dynamics(grid_size: int) -> Dynamics:
    """The toolbox's forward dynamics as a :class:`~service.eye.dynamics.Dynamics` for an
    ``n x n`` grid (see the module docstring): leak ``c n^2 / (1 + c n^2)``, sigma 0.25, no
    "no face" state."""
    added = TOOLBOX_CELL_LEAK * grid_size**2
    return Dynamics(sigma=TOOLBOX_SIGMA, leak=added / (1.0 + added), vanish=0.0, appear=0.0)


@dataclass(frozen=True)
class ToolboxStep:
    """One frame followed the toolbox's way.

    Attributes
    ----------
    face : Face
        The most probable cell as a face: its box is the search's face box when the search
        reported one there, else the cell's rectangle (the toolbox answers a point);
        ``probability`` is the cell's posterior (the toolbox's ``getProb``).
    result : SearchResult
        The frame's one-fixation search.
    ms : float
    """

    face: Face
    result: SearchResult
    ms: float


class ToolboxTracker:
    """One fixation per frame on the carried belief (the toolbox's ``searchNewFrame``).

    Parameters
    ----------
    model : EyeModel
        A model with the per-fixation observation model (the paper's).
    detector : Detector
    """

    def __init__(self, model: EyeModel, detector: Detector) -> None:
        model.require_per_fixation("trackers")
        self.model, self.detector = model, detector
        self.dynamics = toolbox_dynamics(model.grid_size)
        self.options = SearchOptions(max_fixations=1, trace=False)
        self._plans: dict[tuple[int, int], FoveaPlan] = {}
        self._belief: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the belief (a new video; the toolbox's key press)."""
        self._belief = None

    def step(self, gray: np.ndarray | ReducedImage) -> ToolboxStep:
        """Predict, fixate once, update, answer the most probable cell.

        Parameters
        ----------
        gray : (H, W) uint8 or ReducedImage
        """
        t0 = time.perf_counter()
        image = ReducedImage.checked(gray, self.model.grid_size)
        n = self.model.grid_size
        if self._belief is None:
            prior = np.full((n, n), 1.0 / n**2)
        else:
            prior, _ = self.dynamics.predict(self._belief, 0.0)
        belief = PriorBelief(prior, 0.0)
        size = (image.width, image.height)
        if size not in self._plans:
            self._plans[size] = self.model.plan(image.width, image.height, self.detector.window)
        result = search(image, self.model, self.detector, self.options, self._plans[size], belief)
        post, _ = posterior_state(belief)
        self._belief = post / post.sum()
        row, col = divmod(int(np.argmax(self._belief)), n)
        grid = Grid(image.width, image.height, n)
        found = [f for f in result.faces if f.cell == (col, row)]
        p = float(self._belief[row, col])
        if found:
            face = dataclasses.replace(found[0], probability=p)
        else:
            face = Face(grid.cell_rect(col, row), grid.cell_center(col, row), (col, row), p, p)
        return ToolboxStep(face=face, result=result, ms=(time.perf_counter() - t0) * 1000.0)
