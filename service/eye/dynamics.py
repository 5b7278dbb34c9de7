"""Belief dynamics between video frames: the prediction step of eq. 20.

In a video the face moves between frames, so the belief carried from frame ``t - 1`` to
frame ``t`` is first pushed through a transition model ``p(S_t = i | S_{t-1} = h)``
(eq. 20's sum over ``h``), then updated by the new frame's fixations as in a still image.
The hypotheses are the ``n * n`` face cells and "no face" (:mod:`service.eye.belief`). The
transition model here:

- a face stays a face with probability ``1 - vanish`` and then moves by a Gaussian step of
  ``sigma`` cells per axis (a diffusion over the grid, renormalised at the borders), except
  that with probability ``leak`` it jumps anywhere (uniform over the cells);
- "no face" becomes a face with probability ``appear`` (uniform over the cells).

:class:`PriorBelief` is a :class:`~service.eye.belief.Belief` whose prior over cells is
not uniform -- the predicted belief a frame's search starts from
(:func:`service.eye.search.search`'s ``initial_belief``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .belief import Belief, _logsumexp
from .grid import Grid, Rect

MAX_STEPS = 120
"""Most prediction steps :meth:`Dynamics.predict` applies at once (4 s of 30 fps video)."""


@dataclass(frozen=True)
class Dynamics:
    """The transition model of eq. 20 (see the module docstring).

    Parameters
    ----------
    sigma : float
        Standard deviation of a face's step per frame, in grid cells per axis (>= 0; 0 = the
        face does not move).
    leak : float
        Probability that a face jumps anywhere (a cut, a fast move), in [0, 1].
    vanish : float
        Probability that a face leaves (face -> "no face"), in [0, 1).
    appear : float
        Probability that a face appears where there was none ("no face" -> face), in [0, 1].
    """

    sigma: float = 1.0
    leak: float = 0.05
    vanish: float = 0.05
    appear: float = 0.2

    def __post_init__(self) -> None:
        if self.sigma < 0:
            raise ValueError(f"sigma must be >= 0, got {self.sigma}")
        for name in ("leak", "appear"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.vanish < 1.0:
            raise ValueError(f"vanish must be in [0, 1), got {self.vanish}")

    def to_dict(self) -> dict[str, float]:
        return {"sigma": self.sigma, "leak": self.leak, "vanish": self.vanish, "appear": self.appear}

    @classmethod
    def from_dict(cls, d: dict) -> "Dynamics":
        return cls(**{k: float(d[k]) for k in ("sigma", "leak", "vanish", "appear") if k in d})

    def diffusion_matrix(self, n: int) -> np.ndarray:
        """(n, n) float64 ``D[i, h]``: the 1-D Gaussian step from index ``h`` to ``i``,
        each column summing to 1 (mass that would leave the grid stays at its border side)."""
        i = np.arange(n, dtype=float)
        if self.sigma == 0:
            return np.eye(n)
        d = np.exp(-0.5 * ((i[:, None] - i[None, :]) / self.sigma) ** 2)
        return d / d.sum(axis=0, keepdims=True)

    def stay_probability(self, steps: int) -> float:
        """The chance that a face is still in view and has not jumped after ``steps`` frames:
        ``((1 - vanish) (1 - leak)) ** steps``, the share of a face's mass the chain keeps near
        its place (what a frame answered from the prediction alone reports)."""
        return ((1.0 - self.vanish) * (1.0 - self.leak)) ** steps

    def predict(self, face: np.ndarray, no_face: float, steps: int = 1) -> tuple[np.ndarray, float]:
        """Prediction steps (eq. 20's sum over the previous state), one per frame elapsed.

        Parameters
        ----------
        face : (n, n) float
            ``P(S_{t-1} = cell)`` per ``[row, col]`` (sums to ``1 - no_face``).
        no_face : float
            ``P(S_{t-1} = no face)``.
        steps : int
            Frames elapsed since the belief was last updated (>= 1): a video frame the
            tracker did not search (e.g. one the service answered ``skipped``) still
            passed, and the face may have moved during it. At most :data:`MAX_STEPS` are
            applied (by then the belief is near the chain's stationary state anyway).

        Returns
        -------
        face : (n, n) float64
            ``P(S_{t-1+steps} = cell)`` before the new frame's evidence.
        no_face : float
        """
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        face = np.asarray(face, float)
        d = self.diffusion_matrix(face.shape[0])
        for _ in range(min(int(steps), MAX_STEPS)):
            face, no_face = self._step(face, no_face, d)
        return face, no_face

    def _step(self, face: np.ndarray, no_face: float, d: np.ndarray) -> tuple[np.ndarray, float]:
        """One frame of the chain (``d`` = :meth:`diffusion_matrix`)."""
        n = face.shape[0]
        moved = d @ face @ d.T  # rows by D, columns by D: a separable 2-D Gaussian step
        mass = float(face.sum())
        stay = 1.0 - self.vanish
        spread = (1.0 - self.leak) * moved + self.leak * mass / (n * n)
        out = stay * spread + no_face * self.appear / (n * n)
        new_none = mass * self.vanish + no_face * (1.0 - self.appear)
        total = float(out.sum()) + new_none
        return out / total, new_none / total


def drift(face: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """A belief's face mass moved by a mean step: eq. 20's transition with a drift.

    Parameters
    ----------
    face : (n, n) float
        Mass per cell (``[row, col]``).
    dx, dy : float
        The step in cells (columns, rows); a fractional step splits each cell's mass
        between the two whole-cell steps around it (linearly).

    Returns
    -------
    (n, n) float64
        The moved mass, with the same total: mass pushed past a border stays in the border
        cells.
    """
    out = np.asarray(face, float)
    for axis, d in ((1, dx), (0, dy)):
        whole = int(np.floor(d))
        part = d - whole
        out = (1.0 - part) * _shift(out, whole, axis) + part * _shift(out, whole + 1, axis)
    return out


def _shift(a: np.ndarray, k: int, axis: int) -> np.ndarray:
    """``a`` moved ``k`` cells along ``axis``, piling what leaves onto the border cells."""
    m = np.moveaxis(a, axis, 0)
    dest = np.clip(np.arange(m.shape[0]) + k, 0, m.shape[0] - 1)
    out = np.zeros_like(m)
    np.add.at(out, dest, m)
    return np.moveaxis(out, 0, axis)


class PriorBelief(Belief):
    """A :class:`~service.eye.belief.Belief` with a given prior over cells.

    Parameters
    ----------
    cell_prior : (n, n) float
        Prior mass of each face cell (``[row, col]``), >= 0; with ``no_face_prior`` it is
        normalised to sum to 1.
    no_face_prior : float
        Prior of "no face", in [0, 1).
    later_no_face_prior : float, optional
        Prior of "no other face" once cells are ruled out (a later round of ``max_faces``):
        the carried ``no_face_prior`` is about the face already found, so without this a
        tracking look's leftover mass would beat a tiny "no face" and become a second face
        with no detection behind it. The tracker passes the model's own no-face prior, as a
        fresh search's later rounds have. ``None``: ``no_face_prior`` throughout.
    """

    def __init__(self, cell_prior: np.ndarray, no_face_prior: float, later_no_face_prior: float | None = None) -> None:
        prior = np.asarray(cell_prior, float)
        if prior.ndim != 2 or prior.shape[0] != prior.shape[1] or np.any(prior < 0) or prior.sum() <= 0:
            raise ValueError("cell_prior must be a square (n, n) array of non-negative mass with a positive sum")
        if later_no_face_prior is not None and not 0.0 <= later_no_face_prior < 1.0:
            raise ValueError("later_no_face_prior must be in [0, 1)")
        super().__init__(prior.shape[0], no_face_prior)
        self.cell_prior = prior / prior.sum() * (1.0 - no_face_prior)
        self.later_no_face_prior = later_no_face_prior

    def _posterior(self) -> np.ndarray:
        if self._log_post is None:
            open_prior = np.where(self.suppressed, 0.0, self.cell_prior)
            total = float(open_prior.sum())
            none = self.no_face_prior
            if self.later_no_face_prior is not None and self.suppressed.any():
                none = self.later_no_face_prior
            if total > 0:  # as in Belief: the face prior is spread over the open cells again
                open_prior *= (1.0 - none) / total
            with np.errstate(divide="ignore"):
                log_cells = np.log(open_prior) + self.evidence
            log_none = np.log(none) if none > 0 else -np.inf
            lp = np.append(log_cells.ravel(), log_none)
            if not np.isfinite(lp).any():
                lp[-1] = 0.0
            self._log_post = lp - _logsumexp(lp)
        return self._log_post


def posterior_state(belief: Belief) -> tuple[np.ndarray, float]:
    """The posterior of ``belief`` with no cell suppressed: what a frame hands to the next.

    Returns
    -------
    face : (n, n) float64
        ``P(face in cell | observations)`` (``[row, col]``).
    no_face : float
    """
    if isinstance(belief, PriorBelief):
        with np.errstate(divide="ignore"):
            log_cells = np.log(belief.cell_prior) + belief.evidence
    else:
        log_cells = np.log((1.0 - belief.no_face_prior) / belief.n**2) + belief.evidence
    log_none = np.log(belief.no_face_prior) if belief.no_face_prior > 0 else -np.inf
    lp = np.append(log_cells.ravel(), log_none)
    p = np.exp(lp - _logsumexp(lp))
    return p[:-1].reshape(belief.n, belief.n), float(p[-1])


def box_prior(grid: Grid, box: Rect, no_face: float = 0.0) -> tuple[np.ndarray, float]:
    """A belief state that says "the face is the one in ``box``": all face mass on the cell
    of the box's centre (a hint from a previous answer), to be pushed through
    :meth:`Dynamics.predict`.

    Returns
    -------
    face : (n, n) float64
    no_face : float
    """
    col, row = grid.cell_of(*box.center)
    return cell_prior(grid.n, (col, row), no_face)


def cell_prior(n: int, cell: tuple[int, int], no_face: float = 0.0) -> tuple[np.ndarray, float]:
    """All face mass ``1 - no_face`` on ``cell`` ``(col, row)`` of an ``n x n`` grid."""
    col, row = cell
    if not (0 <= col < n and 0 <= row < n):
        raise ValueError(f"cell {cell} is outside the {n}x{n} grid")
    face = np.zeros((n, n))
    face[row, col] = 1.0 - no_face
    return face, float(no_face)
