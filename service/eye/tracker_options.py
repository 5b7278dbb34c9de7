"""How a :class:`~service.eye.tracking.FaceTracker` follows faces: its options, and the
sets of them the service and the earlier sessions use."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .cut_test import CUT_THRESHOLD
from .dynamics import Dynamics
from .grid import Rect
from .results import SearchOptions


FACE_SIDES = ("longer", "width")
"""The sides of a box :attr:`TrackerOptions.face_side` may take as the followed face's size."""


@dataclass(frozen=True)
class TrackerOptions:
    """How a :class:`FaceTracker` follows faces.

    Parameters
    ----------
    dynamics : Dynamics
        The transition model between frames.
    cut_threshold : float
        A frame whose :func:`~service.eye.cut_test.cut_score` against the last frame seen exceeds this is a scene
        cut (the belief is reset to the model's prior). Fitted to the 16 training clips'
        labelled cuts by ``select-dynamics`` (docs/results/track_dynamics_cnn_cuts.json:
        no error in 944 transitions); the service's tracker uses it. Before the sixth
        session the test was the mean absolute difference of 32x18 thumbnails at 26.9,
        which missed 6 of those 32 cuts.
    window_faces : float
        A tracking look's window is this many face sides (of the largest followed face,
        counted in the grid's shorter cell side)...
    min_window : int
        ... but at least this many cells (odd).
    look_face_px : float
        A tracking look renders the followed face at about this side in pixels (at least
        the model's own resolution): a large face is looked at coarsely (bounded glimpses
        only, see :func:`~service.eye.local_look.local_plan`).
        The window and the size were chosen on the training clips (docs/tracking.md): 2
        face sides and 5 cells cost half the detector time of 3 and 7 at the same hit rate;
        a face rendered at 24 px lost faces (hit rate 0.864 -> 0.836); with finer looks and
        the full-scan fallback, 40 px lost fewer faces than 32 px (11 re-acquisitions of
        360 frames instead of 23) at a lower mean cost.
    face_side : {"longer", "width"}
        Which side of the followed face's box is its size for the next look (its window and
        resolution): the longer one, or the width. The CNN's boxes are taller than the face
        (on the training clips about 1.2-1.4 times the labelled side, their widths about
        1.0-1.15 times), so by the longer side a look renders the face smaller than
        ``look_face_px`` says; the cascade's boxes are square, so both are the same for it.
        "width": chosen on 66 training clips in the eighth session (docs/tracking.md, "The
        followed face's size"): hit rate 0.983 -> 0.991 (the full CNN 0.986) at 0.94x the
        mean time; "longer" before.
    finer_looks : bool
        Let a tracking look render a small face at ``look_face_px`` too, finer than the
        model's own resolution (:func:`~service.eye.local_look.local_plan`'s ``finer``);
        ``False``: never finer than the model (a 40 px face at 720p is seen at 17 px), and
        a small face a full scan found is lost by the next look.
    min_probability : float
        A face the tracking looks report is kept only if its posterior reaches this (a
        face the belief merely predicts, with no detection to back it, is not); otherwise
        the face counts as lost and the whole frame is searched.
    look : SearchOptions
        The tracking search (its stop rules; ``max_faces`` is taken from ``max_faces``).
    wide : SearchOptions
        The whole-frame search of acquisition and re-acquisition.
    scan_gap : int
        With ``wide.fallback="full"``: after a full scan that found no face (none kept by
        ``scan_min_probability``), the next ones in the same scene (until a cut) wait until
        more than this many frames have passed (the whole-frame search runs without its
        fallback meanwhile): a face-free view is not scanned whole on every frame.
        0: a scan whenever the eye finds no face. 5 and 0.5 below: chosen on the training
        clips (docs/tracking.md).
    scan_min_probability : float
        A full scan's face is kept only if its probability reaches this. That probability is
        the full scan's (:func:`~service.eye.baseline.full_scan`): the share of all the
        scan's box scores that falls in the face's cell, not the face box's own score. A lone
        stray box therefore gets 1.0, and a real face among several weak strays less than
        0.5 (seventh session: a 0.91 box among five of 0.21-0.32 got 0.425 and was dropped,
        on a test clip, docs/tracking.md; such a face is now kept by ``scan_min_score``). The
        value was chosen with this meaning on the training clips; each face kept that is not
        one costs a tracking look that loses it and another scan.
    scan_min_score : float
        With a model whose observation alphabet bins detector scores (``confidence_bins``:
        the CNN's), a full scan's face whose best box scores at least this is kept whatever
        its share (``scan_min_probability``): a real face among weak strays. 0: the share
        alone decides (always, for the cascade, whose boxes all score 1). 0.5 (the share's
        own threshold, not tuned): chosen on 26 training clips in the seventh session
        (docs/tracking.md, "A scan's face kept by its box's score"): hit rate 0.970 -> 0.977,
        cuts within 3 frames 51 -> 52 of 52, at 0.94x the mean time.
    sweep_every : int
        While no face is followed in a scene (not on its first frame), the whole-frame
        search runs on every this-many-th frame only; on the frames between, one *sweep*
        look of ``sweep_window`` cells at the most probable cell of the last failed
        search's belief, carried through the dynamics (the toolbox's one fixation per frame,
        applied to the area: an acquisition at 720p is a single glimpse of the whole frame).
        1: the whole-frame search on every such frame. 5 and 9 cells: chosen on the training
        clips (docs/tracking.md; every 8th frame re-acquired later, with the finer sweeps and
        no scan of a new scene). Both detectors' own is every 8th frame with one-fixation
        sweeps at the model's resolution (thirteenth session, :data:`LIGHT_SWEEPS`).
    sweep_window : int
        The sweep look's window, cells (odd).
    sweep_face_px : float
        0: the sweep looks at the model's resolution (it then sees no face the failed
        whole-frame search could not). > 0: it renders a face of this side (pixels of the
        full frame) at about ``look_face_px``, as a tracking look renders a followed face, so
        that a face too small for the model's glimpse can be found by the sweeps; each failed
        look lowers the belief on its window, so the next one goes elsewhere (a tiling in
        the belief's order).
    sweep_fixations : int
        Fixations of a sweep at most (up to the tracking look's ``max_fixations``): each
        finer one costs about a whole-frame glimpse.
    sweep_min_probability : float
        A face a sweep finds is kept only if its posterior reaches this (and
        ``min_probability``): a finer sweep renders texture the model's tables were not
        fitted on, and its false faces score lower than its true ones.
    wide_from_lost : bool
        While no face is followed, the periodic whole-frame search starts from the carried
        belief of the failed searches (eq. 20's prediction) instead of the model's prior, so
        the sweeps after it go on where the last ones left off; a cut still starts afresh.

        The sweep settings were chosen on 16 training clips in four rounds (docs/tracking.md,
        "Finer sweeps"): finer sweeps at 60 px find faces too small for a 720p glimpse; their
        faces are kept at 0.98 (false positives on face-free frames 14 -> 3 %); one fixation,
        so that a sweep costs no more than the glimpse it stands in for (the WebSocket's frame
        budget), and the whole-frame searches between sweeps carry the belief, without which
        one-fixation sweeps restart their tiling every 5th frame (hit rate 0.938 -> 0.960 at
        1.06x the mean time of the model-resolution sweeps before). Two fixations found
        more (0.973) at about one glimpse more per swept frame.
    scan_new_scene : bool
        On a new scene (the first frame, or a cut) whose whole-frame search finds no face,
        scan the whole frame with the detector (as ``wide.fallback="full"`` does on every
        failed whole-frame search), keeping the faces that reach ``scan_min_probability``:
        faces too small for the model's glimpse are then found on the cut frame, not by the
        sweeps frames later. Needs full-resolution frames. Chosen on the 16 training clips in
        the sixth session (docs/tracking.md, "A new scene scanned whole"): cuts re-acquired
        within 3 frames 30/32 -> 32/32, hit rate 0.960 -> 0.972, at 1.01x the mean time.
    verify_score : float
        With ``scan_new_scene`` and a model that bins detector scores (the CNN's): a new
        scene's whole-frame search whose face has no box scoring at least this in its cell
        (:attr:`~service.eye.results.Face.score`) is checked by the same scan, whose answer
        then stands (:attr:`~service.eye.results.SearchOptions.fallback_score`). Such a face
        is often a stray -- a large box over texture -- while the scene's real face is too
        small for the glimpse, and the tracking looks would follow the stray for many
        frames. 0: only a search that finds no face is scanned (before the eighth session).
        0.7: chosen from 0.5-0.8 on 46 training clips in the eighth session (docs/tracking.md,
        "A new scene's face on weak boxes"): hit rate 0.967 -> 0.992 (the full CNN 0.993),
        cuts within 3 frames 88 -> 92 of 92, at 1.08x the mean time.
    verify_probability : float
        With ``scan_new_scene`` and a model whose detector does not score its boxes (the
        cascade's kind; a CNN model is checked by ``verify_score``): a new scene's
        whole-frame search whose face has a probability under this is checked by the same
        scan, whose answer then stands
        (:attr:`~service.eye.results.SearchOptions.fallback_probability`). On training clips
        the cascade's new-scene faces that were not a hit were large strays the eye gave
        0.41-0.78. 0: off, as kept in the ninth session (docs/tracking.md, "The cascade's weak
        new-scene faces"): on 66 training clips 0.6 gained 0.002 of the hit rate (the bar was
        0.005) at 1.05x the mean time, 0.7 and 0.8 lost 0.001.
    verify_keeps_eye : bool
        When a new scene's check (``verify_score``, ``verify_probability``) runs the scan and
        the scan keeps no face (``scan_min_probability``, ``scan_min_score``), the eye's own
        face stands instead of no face. ``False``: the scan's answer stands, whatever it is, as
        kept in the ninth session (docs/tracking.md): with the cascade's check at 0.6 it gained
        0.0003 of the hit rate on 66 training clips (the bar was 0.005).
    verify_reacquire : bool
        With ``scan_new_scene``: a lost face's whole-frame search (mode ``"reacquire"``) is
        checked by the same scan as a new scene's (no face, or a face on boxes under
        ``verify_score``), at most once per ``scan_gap`` frames after a scan that found
        nothing. On a training clip the CNN's look lost a 73 px face at the frame's edge, and
        for 28 frames each re-acquisition took a 440-616 px box scoring 0.23-0.48 (twelfth
        session, docs/tracking.md). Off, as kept there: on 146 training clips it found 0.987
        of the faces against 0.978, but at 1.55-2.0x the time and with 100 more false faces.
    scan_scale : float
        Every whole-frame scan of the tracker (``scan_new_scene``'s, and ``wide.fallback``'s,
        whose own ``fallback_scale`` this replaces) runs on the frame resized by this factor
        (:func:`~service.eye.baseline.full_scan`'s ``scale``): a face of side ``s`` is seen at
        ``s * scan_scale`` pixels. 1: every pixel, as kept in the ninth session
        (docs/tracking.md, "The whole-frame scan at a lower resolution"): on 66 training
        clips 0.75 cost 0.007 of the hit rate (the bar was 0.003) for 0.88x the mean time.
    rescan_full : bool
        With ``scan_scale`` < 1: a reduced scan that keeps no face (``scan_min_probability``,
        ``scan_min_score``) is followed at once by the scan of every pixel, whose answer
        stands (:meth:`~service.eye.track_search.TrackSearch.rescanned`). The reduced scan
        then finds the larger of the faces the glimpse missed at its lower cost, and a face
        only every pixel shows is still found on the same frame, at the cost of both scans.
        Off by default; the CNN's own, at 0.75 (:data:`DETECTOR_TRACKING`).
    rescan_min_score : float
        With ``rescan_full`` and a model that bins detector scores (the CNN's): the reduced
        scan's answer stands only if its first face's best box scores at least this
        (:attr:`~service.eye.results.Face.score`); else every pixel is scanned. On training
        clips the reduced scan's wrong faces were strays whose boxes scored 0.52-0.69, where
        the scan of every pixel found the face at 0.86 (twelfth session, docs/tracking.md).
        0: any face the reduced scan keeps stands (on 106 training clips, at 0.75, it lost 0.0034
        of the hit rate to such strays). The CNN's own 0.7 (:data:`DETECTOR_TRACKING`).
    look_every : int
        A followed face is looked at on every ``look_every``-th frame only. The frames
        between are answered from the prediction alone (mode ``"predict"``, no detector
        run): each face moved on at its track's last velocity
        (:meth:`~service.eye.tracks.TrackBook.predict`), its probability times the
        dynamics' :meth:`~service.eye.dynamics.Dynamics.stay_probability`. The cut test
        still runs on every frame, and a face whose predicted box would leave the frame is
        looked at. 1: a look on every frame. Asked on the 66 training clips (tenth session,
        docs/tracking.md, "Frames answered from the prediction"): every second frame, with
        ``drift``, cost 0.005 of the hit rate (the bar was 0.003) and 4 false faces for 0.79x
        the CNN tracker's time, so the default stays 1. Both detectors' own choices are
        every second frame (:data:`DETECTOR_TRACKING`): the cascade's since the tenth
        session, the CNN's since the eleventh, on the model's sweeps.
    predict_confirmed : bool
        With ``look_every`` > 1, a face is predicted only after a tracked frame (a tracking
        look saw it), not straight after the whole-frame search that found it: on the
        training clips most of the false faces on predicted frames were an acquisition's
        stray carried on (docs/tracking.md).
    drift : bool
        A tracking look starts from the carried belief moved on at the followed face's
        velocity too (:func:`~service.eye.dynamics.drift`, the track's last step per frame
        times the frames elapsed): a transition with a mean step, not only a diffusion
        around the last place. ``False``: the diffusion alone. With ``look_every`` > 1 it
        kept the looks after predicted frames from losing fast faces (training clips); with
        a look on every frame it changed little (hit rate 0.9905 -> 0.9888), so it is off.
    reacquire_at_once : bool
        When a tracked frame's looks lose the face, the whole-frame search runs on the same
        frame (mode ``"reacquire"``). ``False``: that frame is answered from the looks alone
        (mode ``"track"``, no face) and the next frame runs the whole-frame search (the sweeps
        wait for it), so no frame pays for a look and a whole-frame search: at 30 frames/s
        such a frame (70-80 ms on the server at 720p) pushed the next waiting frame out.
        Asked for ``/v1/track`` in the eleventh session (docs/tracking.md, "A lost face's
        search on the next frame"): off, a training clip's late frames fell from 40 to 4 over
        two runs, but 3 fewer faces were found in each (the bar was 0.005 of the hit rate),
        so the stream keeps it on (``track_reacquire``).
    discover_every : int
        With ``max_faces`` > 1: a tracked frame whose looks report fewer faces than
        ``max_faces`` also runs the whole-frame search (without the full-scan fallback) when
        at least this many frames have passed since the last one, and adds the faces it
        finds away from the followed ones (:meth:`FaceTracker._discover`). 5: the sweep's
        period, fixed before the grouped training clips were run (docs/tracking.md). 0: never.
    max_faces : int
        Faces to follow at most.
    max_missed : int
        Frames a lost track keeps its identity (:class:`~service.eye.tracks.TrackBook`).
    """

    dynamics: Dynamics = Dynamics()
    cut_threshold: float = CUT_THRESHOLD
    window_faces: float = 2.0
    min_window: int = 5
    look_face_px: float = 40.0
    face_side: str = "width"
    finer_looks: bool = True
    min_probability: float = 0.5
    look: SearchOptions = SearchOptions(max_fixations=2, confidence=0.9, trace=False)
    wide: SearchOptions = SearchOptions(trace=False)
    scan_gap: int = 5
    scan_min_probability: float = 0.5
    scan_min_score: float = 0.5
    sweep_every: int = 5
    sweep_window: int = 9
    sweep_face_px: float = 60.0
    sweep_fixations: int = 1
    sweep_min_probability: float = 0.98
    wide_from_lost: bool = True
    scan_new_scene: bool = True
    verify_score: float = 0.7
    verify_probability: float = 0.0
    verify_keeps_eye: bool = False
    verify_reacquire: bool = False
    scan_scale: float = 1.0
    rescan_full: bool = False
    rescan_min_score: float = 0.0
    look_every: int = 1
    predict_confirmed: bool = True
    drift: bool = False
    reacquire_at_once: bool = True
    discover_every: int = 5
    max_faces: int = 1
    max_missed: int = 2

    def looking_every(self, n: int) -> "TrackerOptions":
        """These options with a look on every ``n``-th frame and, for ``n`` > 1, the looks
        after predicted frames started from the drifted belief: the setting measured in the
        tenth session (docs/tracking.md: every second frame took 0.79x the CNN tracker's
        time at 0.005 less hit rate on the training clips)."""
        return dataclasses.replace(self, look_every=n, drift=n > 1)

    def face_px(self, box: Rect) -> float:
        """The side (pixels) of a followed face whose box is ``box``, by :attr:`face_side`."""
        return float(box.w if self.face_side == "width" else max(box.w, box.h))

    def __post_init__(self) -> None:
        checks = (
            (("cut_threshold", "window_faces", "look_face_px"), lambda v: v > 0, "> 0"),
            (("max_faces", "sweep_every", "sweep_fixations", "look_every"), lambda v: v >= 1, ">= 1"),
            (("sweep_face_px", "discover_every", "scan_gap"), lambda v: v >= 0, ">= 0"),
            (("min_probability", "scan_min_probability", "sweep_min_probability", "scan_min_score",
              "verify_score", "verify_probability", "rescan_min_score"), lambda v: 0 <= v <= 1,
             "in [0, 1]"),
            (("min_window", "sweep_window"), lambda v: v >= 1 and v % 2 == 1, "an odd number of cells"),
            (("scan_scale",), lambda v: 0 < v <= 1, "in (0, 1]"),
        )
        if self.face_side not in FACE_SIDES:
            raise ValueError(f"face_side must be one of {FACE_SIDES}, got {self.face_side!r}")
        for names, ok, rule in checks:
            for name in names:
                if not ok(getattr(self, name)):
                    raise ValueError(f"{name} must be {rule}")


MODEL_SWEEPS = {"sweep_face_px": 0.0, "sweep_fixations": 2, "sweep_min_probability": 0.5, "wide_from_lost": False,
                "sweep_every": 5}
"""The :class:`TrackerOptions` fields of the sweeps before the fifth session: at the model's
resolution, two looks per swept frame, the whole-frame searches between them (on every 5th
frame) from the prior. They find fewer of the faces the glimpse misses (hit rate 0.938 against the
default's 0.960 on the training clips) but cost about 13 ms per swept frame at 720p against
the default's 40-50 ms, which a 30 frames/s stream cannot wait for while no face is
followed: the WebSocket's default (``track_sweeps``, docs/tracking.md, "Finer sweeps")."""


STREAM_OPTIONS = {**MODEL_SWEEPS, "scan_new_scene": False, "rescan_full": False}
"""The :class:`TrackerOptions` fields ``/v1/track`` replaces by default (``track_sweeps="model"``)
for a 30 frames/s stream: :data:`MODEL_SWEEPS`, with the whole-frame search on every 5th frame
while no face is followed, as the stream was measured (the detectors' own is every 8th since
the thirteenth session, :data:`LIGHT_SWEEPS`), and no full scan of a new scene (a 720p scan
is 150-200 ms, five or six frame intervals, and the tracker then needs every frame decoded in
full). An operator's ``track_scan_scale`` turns that scan on at one scale only, as it was
measured in the eleventh session: no second scan of every pixel after it (``rescan_full``)."""


FINER_SWEEPS = {name: getattr(TrackerOptions(), name) for name in MODEL_SWEEPS}
"""The :class:`TrackerOptions` fields of the fifth session's finer sweeps, which are their
defaults (the fields :data:`MODEL_SWEEPS` replaces): a 60 px face rendered at 40 px, one look per swept frame, the whole-frame
searches between them from the carried belief, on every 5th frame (``track_sweeps="finer"``)."""


LIGHT_SWEEPS = {**MODEL_SWEEPS, "sweep_fixations": 1, "sweep_every": 8}
"""The :class:`TrackerOptions` fields of both detectors' own sweeps since the thirteenth session
(:data:`DETECTOR_TRACKING`): at the model's resolution, one fixation, the whole-frame search
on every 8th frame while no face is followed."""


DETECTOR_TRACKING: dict[str, dict] = {"haar": {**LIGHT_SWEEPS, "look_every": 2, "drift": True},
                                      "cnn": {**LIGHT_SWEEPS, "look_every": 2, "drift": True,
                                              "scan_scale": 0.75, "rescan_full": True, "rescan_min_score": 0.7}}
"""The :class:`TrackerOptions` fields chosen for one detector kind (``Backend.name``) on its
own training clips, over the defaults (which were chosen for the CNN before the eleventh
session).

- The cascade: a look on every second frame, the frames between predicted (tenth session,
  docs/tracking.md; on 66 training clips hit rate 0.874 -> 0.871 (bar 0.003), 2 more false
  faces (bar 2), 0.85x the time); then the CNN's lighter sweeps (:data:`LIGHT_SWEEPS`) instead
  of the finer ones (thirteenth session, docs/tracking.md, "Lighter sweeps for the cascade";
  on the same clips hit rate 0.8711 -> 0.8688 (bar 0.003), the same cuts, 5 fewer false
  faces, 0.94x the time).
- The CNN: the model's sweeps (:data:`MODEL_SWEEPS`) instead of the finer ones, since a new
  scene is scanned whole (eleventh session, docs/tracking.md, "The CNN tracker's sweeps"; on
  66 training clips hit rate 0.9905 -> 0.9877 (bar 0.003), 15 fewer false faces, 0.88x the
  time); then a look on every second frame, with drift (the same session, decided on 20 new
  training clips: hit rate 0.9753 -> 0.9829, the same false faces and cuts, 0.77x the time).
  Its stream keeps a look on every frame (:data:`SERVICE_LOOK_EVERY`).
- The CNN: a new scene's scan at 0.75 of the frame's side first, and at every pixel when it
  keeps no face or one whose best box scores under 0.7 (twelfth session, docs/tracking.md,
  "A new scene's scan at a reduced scale first"; on 106 training clips the same hit rate,
  cuts and false faces at 0.85x the time, on 40 new ones -0.0005 at 0.83x).
- The CNN: while no face is followed, one-fixation sweeps (:data:`LIGHT_SWEEPS`), and the
  whole-frame search on every 8th frame instead of every 5th (thirteenth session,
  docs/tracking.md, "Lighter sweeps for the CNN"; on 106 training clips hit rate
  0.9799 -> 0.9786 (bar 0.003), the same cuts, 16 fewer false faces, 0.84x the time; on 40
  new ones the same hits at 0.86x)."""


SERVICE_LOOK_EVERY: dict[str, int] = {"cnn": 1}
"""The ``look_every`` ``/v1/track`` uses for a detector kind when the client names none and it
differs from :data:`DETECTOR_TRACKING`'s (applied by :meth:`TrackerOptions.looking_every`).
The CNN's stream keeps a look on every frame: with the stream's sweeps it was measured with a
look on every second frame only in the tenth session (0.8861 against 0.8898 of the training
clips' faces, docs/tracking.md), and with the finer sweeps (``track_sweeps="finer"``) that
cost 0.005 of the hit rate; no rule adopted either."""


def detector_options(detector: str, look_every: int | None = None, **fields) -> TrackerOptions:
    """A tracker's options for the detector kind ``detector`` ("haar", "cnn"): the defaults,
    then that detector's :data:`DETECTOR_TRACKING`, then ``fields``; ``look_every`` (a
    user's), when given, replaces the detector's own by :meth:`TrackerOptions.looking_every`."""
    options = TrackerOptions(**{**DETECTOR_TRACKING.get(detector, {}), **fields})
    return options if look_every is None else options.looking_every(look_every)
