"""A tracking look: the fovea without its coarse, whole-frame patches.

When last frame's belief already says where the face is, a fixation need not look at the
whole frame: a ``window``-cell patch around the fixated cell (and the model's finer
scales inside it) is enough, at a fraction of the detector pixels. Outside the patch such a
look sees nothing, so it must say nothing there either: :class:`WindowedObservation` keeps
the model's evidence (eqs. 21-22) only on the cells the look covered
and gives 0 (no change, a likelihood ratio of 1) everywhere else. Inside the window the
model's tables are used as fitted (with the whole fovea); a face seen by fewer patches gives
weaker evidence than the tables expect, which only makes the look more cautious.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .fovea import FoveaPlan, plan_fovea
from .model import EyeModel


def local_scales(model: EyeModel, window: int) -> tuple[int, ...]:
    """``window`` and the model's finer scales: the patches of a tracking look, largest first."""
    if window < 1 or window % 2 == 0:
        raise ValueError(f"the tracking window must be an odd number of cells, got {window}")
    window = min(window, model.grid_size if model.grid_size % 2 else model.grid_size - 1)
    return (window,) + tuple(s for s in model.fovea.scales if s < window)


def local_plan(model: EyeModel, width: int, height: int, window: int, detector_window: tuple[int, int],
               min_face_px: int | None = None, finer: bool = False) -> FoveaPlan:
    """The plan of a tracking look over a ``width x height`` frame (the model's size rule,
    :func:`~service.eye.fovea.plan_fovea`, applied to :func:`local_scales`).

    Parameters
    ----------
    min_face_px : int, optional
        The smallest face the look must resolve, when it is larger than the model's (a
        followed face of known size can be looked at more coarsely). Only the bounded-glimpse
        rule (``max_patch`` set) reads it.
    finer : bool
        Also when it is smaller than the model's (down to full resolution): a small
        followed face is then rendered larger than the model's own glimpses would (the
        tables were fitted at the model's resolution; the look's evidence is used as is).
    """
    fovea = dataclasses.replace(model.fovea, scales=local_scales(model, window))
    if min_face_px is not None and fovea.max_patch is not None:
        floor = 1 if finer else fovea.min_face_px
        fovea = dataclasses.replace(fovea, min_face_px=max(floor, int(min_face_px)))
    return plan_fovea(width, height, fovea, model.grid_size, detector_window)


@dataclass(frozen=True)
class WindowedObservation:
    """The model's observation model, its evidence limited to the cells a look covered.

    Parameters
    ----------
    inner : MultinomialObservationModel
        The model's (the per-fixation kind; see :func:`local_model`).
    plan : FoveaPlan
        The tracking look's plan; its largest patch at the fixated cell is what was seen.
    """

    inner: Any
    plan: FoveaPlan

    @property
    def n(self) -> int:
        return self.inner.n

    @property
    def n_symbols(self) -> int:
        return self.inner.n_symbols

    @property
    def kind(self) -> str:
        return self.inner.kind

    def covered(self, fixation: tuple[int, int]) -> np.ndarray:
        """(n, n) bool: the cells of the largest patch of a fixation at ``fixation`` ``(col, row)``."""
        scale = self.plan.scales[0]
        c0, r0 = self.plan.patch_span(scale, *fixation)
        mask = np.zeros((self.n, self.n), bool)
        mask[r0 : r0 + scale, c0 : c0 + scale] = True
        return mask

    def evidence(self, fixation: tuple[int, int], fixation_symbols: np.ndarray, new_patches: list) -> np.ndarray:
        """(n, n) float: the inner model's evidence inside the look's window, 0 outside."""
        e = np.asarray(self.inner.evidence(fixation, fixation_symbols, new_patches), float)
        return np.where(self.covered(fixation), e, 0.0)


def local_model(model: EyeModel, plan: FoveaPlan) -> EyeModel:
    """``model`` with its evidence windowed to ``plan``'s looks (:class:`WindowedObservation`).

    Raises
    ------
    ValueError
        For the per-patch model: its tables are indexed by the model's own scales, which a
        tracking look's window is not one of (and its search's ledger needs those scales).
    """
    model.require_per_fixation("tracking looks")
    return dataclasses.replace(model, observation=WindowedObservation(model.observation, plan))
