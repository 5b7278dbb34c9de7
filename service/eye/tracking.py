"""Following faces through a video with a few looks per frame (eq. 20).

:class:`FaceTracker` carries the belief from frame to frame. On each frame it

1. tests for a scene cut (the distance of grey-level histograms of small thumbnails,
   :func:`~service.eye.cut_test.cut_score`): on a cut, and when no
   face is being followed, it *acquires*: the model's own search over the whole frame from
   the model's prior (:func:`~service.eye.search.search`); on a new scene (a cut or the
   first frame) whose search finds no face, with ``scan_new_scene``, the detector then scans
   the whole frame;
2. otherwise it *tracks*: last frame's posterior is pushed through the transition model
   (:class:`~service.eye.dynamics.Dynamics`, eq. 20's prediction) and the search starts
   from that belief with tracking looks (:mod:`service.eye.local_look`: a window of a few
   cells around the fixation instead of the whole frame) and stops as its rules say --
   often after one look near the last face;
3. if the tracking looks end with "no face" (the face left, or the belief was wrong), it
   *re-acquires* at once on the same frame: the whole-frame search from the model's prior
   (with ``reacquire_at_once`` off: on the next frame, this one answered without a face);
4. with ``max_faces`` > 1, a tracked frame whose looks found fewer faces also searches the
   whole frame every ``discover_every`` frames (*discovery*), for faces not followed yet;
5. while no face is followed, the whole-frame search runs on every ``sweep_every``-th
   frame only (from the carried belief), and the frames between get one *sweep* look, finer
   than the model's glimpse, at the most probable cell of the carried belief (still
   answered as ``acquire``);
6. with ``look_every`` > 1, a followed face is looked at on every ``look_every``-th frame,
   and the frames between are answered from the prediction alone (*predict*).

Frames the caller does not search still pass (:meth:`FaceTracker.skip`). Frames may change
size (a stream that adapts its resolution): scaled by the same factor in both directions
(within :data:`SAME_ASPECT`) the faces are followed on, their boxes scaled; a change of
aspect ratio is a new picture and is taken as a cut.

Found faces keep their identities through :class:`~service.eye.tracks.TrackBook`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .cut_test import cut_score, cut_signature
from .detectors import Detector, check_gray
from .dynamics import PriorBelief, drift, posterior_state
from .grid import Grid, cell_distance
from .images import ReducedImage
from .model import EyeModel
from .results import SearchOptions, SearchResult
from .track_search import TrackSearch
from .tracker_options import MODEL_SWEEPS, STREAM_OPTIONS, TrackerOptions
from .track_step import MODES, TrackStep
from .tracks import TrackBook, TrackedFace

__all__ = ["FaceTracker", "TrackStep", "TrackerOptions", "MODEL_SWEEPS", "STREAM_OPTIONS", "MODES", "SAME_ASPECT"]

DISCOVER_APART = 1.5
"""A face a discovery search finds counts as new when its cell is more than this many cells
from every face the tracking looks reported (the hit radius of the evaluation)."""

SAME_ASPECT = 0.02
"""Frame sizes whose width and height ratios differ by at most this (relative) are the
same picture at another resolution."""

@dataclass
class _State:
    """What a tracker carries from one frame to the next."""

    face: np.ndarray | None = None
    no_face: float = 1.0
    signature: np.ndarray | None = None
    """The last frame's :func:`~service.eye.cut_test.cut_signature` (``None``: no frame
    to compare the next one with)."""
    face_px: float = 0.0
    """The followed face's side, pixels of a ``size`` frame."""
    size: tuple[int, int] | None = None
    """The last searched frame's full-resolution ``(width, height)``."""
    elapsed: int = 1
    """Frames since the belief was last updated (1 + the frames skipped since)."""
    cut_pending: bool = False
    """A skipped frame's cut test fired (or the frames changed aspect ratio): the next searched frame acquires."""
    lost: tuple[np.ndarray, float] | None = None
    """With ``sweep_every > 1``: the posterior of the last search that found no face (face
    mass per cell, "no face"), carried while no face is followed."""
    since_wide: int = 0
    """Frames since the last whole-frame search."""
    since_scan: int | None = None
    """Frames since the last full-scan fallback in this scene that found no face (``None``: none)."""
    seen: tuple[TrackedFace, ...] = ()
    """The faces of the last searched frame (what a predicted frame moves on)."""
    result: SearchResult | None = None
    """The last searched frame's search result."""
    tracked: bool = False
    """The last searched frame was a tracked one (its faces seen by tracking looks)."""


class FaceTracker:
    """Follows faces through the frames of one video (one tracker per video and thread).

    Parameters
    ----------
    model : EyeModel
        A model with the per-fixation observation model (the paper's).
    detector : Detector
    options : TrackerOptions
    """

    def __init__(self, model: EyeModel, detector: Detector, options: TrackerOptions = TrackerOptions()) -> None:
        model.require_per_fixation("trackers")
        self.model, self.detector, self.options = model, detector, options
        self.book = TrackBook(options.max_missed)
        self._look = dataclasses.replace(options.look, max_faces=options.max_faces)
        self._wide = dataclasses.replace(options.wide, max_faces=options.max_faces, fallback_scale=options.scan_scale)
        self._wide_no_scan = dataclasses.replace(self._wide, fallback="none")
        scored = bool(model.fovea.confidence_bins)
        self._wide_scan = dataclasses.replace(self._wide, fallback="full",
                                              fallback_score=options.verify_score if scored else 0.0,
                                              fallback_probability=0.0 if scored else options.verify_probability)
        # whether any search of this tracker may scan the whole frame (it then needs full resolution)
        self._scans = self._wide.fallback != "none" or options.scan_new_scene
        self._state = _State()
        self._searches = TrackSearch(model, options)

    def reset(self) -> None:
        """Forget everything (a new video)."""
        self._state = _State()
        self.book.reset()

    def skip(self, gray: np.ndarray | None = None) -> bool:
        """A frame of the video that is not searched (e.g. the service had no time for it).

        Time still passes: the next :meth:`step` applies one more prediction step of the
        dynamics. With the frame's pixels (any resolution: only a small thumbnail's histogram is
        taken, so a 1/8 JPEG decode will do) the cut test also runs on it, so that
        consecutive frames are compared even when most frames are skipped -- without them
        a scene whose light or content changes over a second between two searched frames
        could look like a cut.

        Parameters
        ----------
        gray : (h, w) uint8, optional
            The skipped frame, at any reduction; ``None``: only count it. The next frame
            with pixels then starts a new chain of cut tests (it is not compared across the
            unseen frame: after a gap a moving camera differs like a cut; a real cut in the
            gap is noticed by the tracking look losing the face, then re-acquisition).

        Returns
        -------
        bool
            Whether the cut test fired on it (the next searched frame then acquires).
        """
        st = self._state
        st.elapsed += 1
        if gray is None:
            st.signature = None
            return False
        cut = self._cut_test(check_gray(gray))
        st.cut_pending = st.cut_pending or cut
        return cut

    def _cut_test(self, gray: np.ndarray) -> bool:
        """Compare this frame's cut signature with the last one seen (and keep it)."""
        st = self._state
        signature = cut_signature(gray)
        cut = st.signature is not None and cut_score(signature, st.signature) > self.options.cut_threshold
        st.signature = signature
        return cut

    def reduction(self, width: int, height: int) -> int:
        """The coarsest JPEG reduction (1, 2, 4 or 8) the next :meth:`step` can take a
        ``width x height`` frame at without losing a pixel any of its searches renders
        (:meth:`~service.eye.track_search.TrackSearch.reduction`: the whole-frame search,
        the look near the followed face, the sweep); 1 with the full-scan fallback or the
        scan of a new scene (any frame may be a cut), or when no plan fits the size (the
        step then says why)."""
        if self._scans:
            return 1
        st = self._state
        following = st.face is not None
        try:
            return self._searches.reduction(width, height, self.detector, self._face_px_at(width) if following else None,
                                            sweep=not following and st.lost is not None)
        except ValueError:
            return 1

    def _face_px_at(self, width: int) -> float:
        """The followed face's side in pixels of a frame ``width`` wide."""
        st = self._state
        return st.face_px * width / st.size[0] if st.size else st.face_px

    def _resize(self, size: tuple[int, int]) -> None:
        """The frames are now ``size``: scale what is kept in pixels, or, for another
        aspect ratio, take the frame as a cut."""
        st = self._state
        if st.size is not None and size != st.size:
            sx, sy = size[0] / st.size[0], size[1] / st.size[1]
            if abs(sx / sy - 1.0) > SAME_ASPECT:
                st.cut_pending = True
            else:
                st.face_px *= sx
                self.book.rescale(sx, sy)
            st.seen = ()  # the last answer's boxes are the old size's: look before predicting again
        st.size = size

    def step(self, gray: np.ndarray | ReducedImage) -> TrackStep:
        """Follow the faces into the next frame.

        Parameters
        ----------
        gray : (H, W) uint8 or ReducedImage
            The frame (see the module's note on frames that change size), or its pixels decoded
            at a reduction no coarser than :meth:`reduction` allows (the searches work in
            full-resolution pixels; with the full-scan fallback it must be full resolution).
            The frames :meth:`skip` was told of since the last step count as elapsed: the
            dynamics are applied once per frame, and a cut found on them makes this frame
            acquire.
        """
        t0 = time.perf_counter()
        image = ReducedImage.checked(gray, self.model.grid_size)
        if image.reduction > 1 and self._scans:
            raise ValueError("a tracker that may scan the whole frame (the full-scan fallback, or scan_new_scene) "
                             "needs full-resolution frames")
        st = self._state
        first = st.size is None
        self._resize((image.width, image.height))
        cut = self._cut_test(image.pixels) or st.cut_pending
        new_scene = first or cut
        if not new_scene and st.elapsed < self.options.look_every:
            predicted = self._predict(image, t0)
            if predicted is not None:
                return predicted
        elapsed, st.elapsed, st.cut_pending = st.elapsed, 1, False
        if cut:
            self.book.reset()
            st.since_scan = None
        elif st.since_scan is not None:
            st.since_scan += elapsed
        results: list[SearchResult] = []
        ts = self._searches
        if st.face is None and not cut and st.lost is not None and st.since_wide + elapsed < self.options.sweep_every:
            mode = "acquire"
            st.since_wide += elapsed
            face, no_face = self.options.dynamics.predict(*st.lost, elapsed)
            belief = ts.sweep(image, self.detector, self._look, face, no_face, results)
            if not ts.kept(results[-1], self.options.sweep_min_probability):
                results[-1] = dataclasses.replace(results[-1], faces=())
        elif st.face is None or cut:
            mode = "acquire"
            st.since_wide = 0
            carried = self.options.wide_from_lost and not cut and st.lost is not None
            start = self.options.dynamics.predict(*st.lost, elapsed) if carried else None
            wide = self._wide_scan if new_scene and self.options.scan_new_scene else self._wide_now()
            belief = ts.wide(image, self.detector, wide, results, start=start)
        else:
            mode = "track"
            st.since_wide += elapsed
            face, no_face = self.options.dynamics.predict(st.face, st.no_face, elapsed)
            if self.options.drift:
                face = self._drifted(face, elapsed, image)
            belief = ts.local(image, self.detector, self._look, face, no_face, st.face_px, results)
            lost = not ts.kept(results[-1])
            if lost and self.options.reacquire_at_once:
                mode = "reacquire"
                st.since_wide = 0
                belief = ts.wide(image, self.detector, self._wide_now(lost=True), results)
            elif lost:
                results[-1] = dataclasses.replace(results[-1], faces=())
                st.since_wide = self.options.sweep_every  # the next frame searches the whole frame
            elif self._discovers(results[-1]):
                st.since_wide = 0
                results[-1] = self._discover(image, results[-1])
        result = results[-1]
        if result.fallback:
            result = results[-1] = ts.scan_answer(result, image.pixels, self.detector,
                                                  new_scene and self.options.verify_keeps_eye)
            st.since_scan = None if result.faces else 0  # only a scan that found nothing waits
        self._carry(belief, result)
        faces = self.book.assign(result.faces, elapsed)
        st.seen, st.result, st.tracked = faces, result, mode == "track"
        return TrackStep(
            faces=faces,
            mode=mode,
            cut=cut,
            result=result,
            n_fixations=sum(r.n_fixations for r in results),
            detector_pixels=sum(r.detector_pixels for r in results),
            ms=(time.perf_counter() - t0) * 1000.0,
            elapsed=elapsed,
        )

    def _predict(self, image: ReducedImage, t0: float) -> TrackStep | None:
        """This frame answered from the prediction alone (``look_every``): the last searched
        frame's faces moved on (:meth:`~service.eye.tracks.TrackBook.predict`), each with its
        probability times :meth:`~service.eye.dynamics.Dynamics.stay_probability`; ``None``
        (look instead) when no face is followed, a moved box would leave the frame, or (with
        ``predict_confirmed``) the last searched frame was not a tracked one. The
        belief is not touched: the next searched frame applies every prediction step since."""
        st = self._state
        if st.face is None or not st.seen or st.result is None or (self.options.predict_confirmed and not st.tracked):
            return None
        moved = self.book.predict(st.seen, st.elapsed)
        grid = Grid(image.width, image.height, self.model.grid_size)
        if not all(0 <= b.x and 0 <= b.y and b.x + b.w <= image.width and b.y + b.h <= image.height
                   for b in (tf.face.box for tf in moved)):
            return None
        stay = self.options.dynamics.stay_probability(st.elapsed)
        moved = tuple(TrackedFace(dataclasses.replace(tf.face, cell=grid.cell_of(*tf.face.center),
                                                      probability=tf.face.probability * stay), tf.track_id)
                      for tf in moved)
        result = dataclasses.replace(st.result, faces=tuple(tf.face for tf in moved), map_cell=moved[0].face.cell,
                                     fixations=(), n_fixations=0, search_ms=0.0, detector_pixels=0, fallback=False,
                                     eye_faces=())
        elapsed, st.elapsed = st.elapsed, st.elapsed + 1
        return TrackStep(faces=moved, mode="predict", cut=False, result=result, n_fixations=0, detector_pixels=0,
                         ms=(time.perf_counter() - t0) * 1000.0, elapsed=elapsed)

    def _drifted(self, face: np.ndarray, elapsed: int, image: ReducedImage) -> np.ndarray:
        """The predicted face mass moved on at the first followed face's velocity for ``elapsed`` frames (``drift``)."""
        vx, vy = self.book.velocity(self._state.seen[0].track_id) if self._state.seen else (0.0, 0.0)
        n = self.model.grid_size
        return drift(face, vx * elapsed * n / image.width, vy * elapsed * n / image.height)

    def _discovers(self, look: SearchResult) -> bool:
        """Whether this tracked frame also searches the whole frame for faces not followed:
        ``max_faces`` > 1, the looks found fewer, and ``discover_every`` frames have passed
        since the last whole-frame search."""
        every = self.options.discover_every
        return (self.options.max_faces > 1 and every > 0 and len(look.faces) < self.options.max_faces
                and self._state.since_wide >= every)

    def _discover(self, image: ReducedImage, look: SearchResult) -> SearchResult:
        """The looks' answer with the faces a whole-frame search (without the full-scan
        fallback) finds more than :data:`DISCOVER_APART` cells from every face of the looks
        (most probable first, up to ``max_faces``); fixations and detector pixels of both."""
        found: list[SearchResult] = []
        self._searches.wide(image, self.detector, self._wide_no_scan, found)
        wide = found[-1]
        faces = list(look.faces)
        for f in wide.faces:
            if len(faces) >= self.options.max_faces:
                break
            if all(cell_distance(f.cell, g.cell) > DISCOVER_APART for g in faces):
                faces.append(f)
        return dataclasses.replace(look, faces=tuple(sorted(faces, key=lambda f: -f.probability)),
                                   n_fixations=look.n_fixations + wide.n_fixations,
                                   detector_pixels=look.detector_pixels + wide.detector_pixels)

    def _wide_now(self, lost: bool = False) -> SearchOptions:
        """The whole-frame search's options for this frame: without its full-scan
        fallback while this scene's last scan found nothing, under ``scan_gap`` frames ago;
        for a ``lost`` face with ``verify_reacquire``, the new scene's checked scan, as due."""
        st, gap = self._state, self.options.scan_gap
        due = st.since_scan is None or st.since_scan > gap
        if lost and self.options.verify_reacquire and self.options.scan_new_scene:
            return self._wide_scan if due else self._wide_no_scan
        return self._wide if self._wide.fallback == "none" or due else self._wide_no_scan

    def _carry(self, belief: PriorBelief, result: SearchResult) -> None:
        """Keep the frame's posterior for the next (with every found face, not only the
        first, which is the one the belief followed), or nothing when no face was found.

        After a full-scan fallback the eye's belief had found no face: the faces are the
        scan's, so the next frame starts from them alone (all mass on their cells, as a
        hint from a previous answer does, :func:`~service.eye.dynamics.box_prior`) --
        carrying the eye's posterior would send the next tracking look where it failed.

        A face after the first (``max_faces`` > 1) adds its probability to its cell's mass
        before the belief is normalised (it used to add a whole unit, as much as the entire
        posterior of the first face). With the next frame's later rounds judged against the
        model's own no-face prior (:class:`~service.eye.dynamics.PriorBelief`) a face with
        no detection behind it is not carried on and on, and discovery finds the faces not
        followed; chosen on grouped two-face training clips (docs/tracking.md, "Several faces").
        """
        st = self._state
        if not result.faces:
            st.face, st.no_face, st.face_px = None, 1.0, 0.0
            if self.options.sweep_every > 1:
                face, no_face = posterior_state(belief)
                st.lost = (face / max(face.sum(), 1e-300) * (1.0 - no_face), no_face)
            return
        st.lost = None
        if result.fallback:
            n = self.model.grid_size
            face, no_face = np.zeros((n, n)), 0.0
            extras = result.faces
        else:
            face, no_face = posterior_state(belief)
            face = face / max(face.sum(), 1e-300)
            extras = result.faces[1:]
        for extra in extras:  # a later face weighs what it is believed to be worth (a scan's: a whole unit)
            face[extra.cell[1], extra.cell[0]] += 1.0 if result.fallback else extra.probability
        st.face = face / face.sum() * (1.0 - no_face)
        st.no_face = no_face
        st.face_px = max(self.options.face_px(f.box) for f in result.faces)
