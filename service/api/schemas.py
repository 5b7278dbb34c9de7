"""Pydantic models of the API: request options, responses and errors (= the OpenAPI schema).

The engine's frozen dataclasses (:mod:`service.eye.results`) are converted here, field by
field, into these models; nothing here computes anything about images or beliefs.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from ..eye.results import FALLBACKS, POLICIES, Face, Fixation, SearchOptions, SearchResult
from ..settings import DetectorName

_DEFAULTS = SearchOptions()
"""The engine's defaults: the single source of the API's option defaults."""

Method = Literal["mipomdp", "full"]
Policy = Literal[POLICIES]  # type: ignore[valid-type]
Fallback = Literal[FALLBACKS]  # type: ignore[valid-type]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True)


# --------------------------------------------------------------------------- requests


class DetectParams(BaseModel):
    """Options of one detection, as query parameters or multipart form fields."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    method: Method = Field(
        "mipomdp",
        description="`mipomdp`: the foveated infomax search; `full`: the whole-image scan "
        "with the same detector (the baseline).",
    )
    detector: DetectorName | None = Field(
        None,
        description="Detector backend, each with its own fitted model: `haar` (OpenCV's "
        "Viola-Jones cascade, always installed) or `cnn` (libfacedetection's CNN, the "
        "optional extra `pip install 'digital-eye[cnn]'`). Unset = the server's default "
        "(`DIGITAL_EYE_DEFAULT_DETECTOR`, `haar`). One the server does not serve answers "
        "422 `detector_unavailable`; `GET /v1/info` lists the served ones.",
    )
    policy: Policy = Field(
        _DEFAULTS.policy,
        description="Fixation policy of `mipomdp`: `kernel` (the learned convolutional "
        "policy), `map` (fixate the most probable cell), `random`, `center`.",
    )
    max_fixations: int = Field(
        _DEFAULTS.max_fixations, ge=1, description="Hard cap on fixations per face (`mipomdp`)."
    )
    confidence: float | None = Field(
        _DEFAULTS.confidence,
        gt=0.0,
        le=1.0,
        description="Stop once the largest posterior (a cell or \"no face\") reaches this; "
        "unset = the paper's stop rule (first repeated fixation).",
    )
    deadline_ms: float | None = Field(
        None,
        gt=0.0,
        description="Stop the search after this much wall time and answer with the belief "
        "so far (answers then depend on load). Unset = the server's default (none).",
    )
    max_faces: int = Field(
        _DEFAULTS.max_faces, ge=1, description="Faces to look for; search goes on after each."
    )
    fallback: Fallback = Field(
        _DEFAULTS.fallback,
        description="`full`: when the foveated search finds no face, scan the whole image "
        "before answering (as accurate as `method=full` on faces too small for the fovea, "
        "slower on face-free images); `none`: answer what the eye saw.",
    )
    trace: bool = Field(_DEFAULTS.trace, description="Return the per-fixation trace.")
    belief: bool = Field(
        _DEFAULTS.belief,
        description="With `trace`: each fixation also carries `belief`, the posterior of "
        "every face cell after it (21 x 21, `belief[row][col]`), e.g. to draw a heat map "
        "(about 10 kB of JSON per fixation).",
    )
    scale_factor: float | None = Field(
        None,
        gt=1.0,
        le=2.0,
        description="Detector pyramid step of `haar`; unset = the model's (the paper's "
        "1.1). The `cnn` detector has no such step: setting it there answers 422.",
    )
    seed: int | None = Field(
        _DEFAULTS.seed,
        ge=0,
        le=2**63 - 1,
        description="Seed of the `random` policy; same image + options + seed = same answer.",
    )
    prior_box: str | None = Field(
        None,
        pattern=r"^\s*-?\d+\s*,\s*-?\d+\s*,\s*\d+\s*,\s*\d+\s*$",
        description="`x,y,w,h` of the face in the previous frame (a previous answer's box): "
        "the search starts there, carried over by the belief dynamics (eq. 20), with one "
        "close look, and searches the whole image only if it loses the face. Stateless "
        "tracking behind a load balancer. Not with `prior_cell`; `mipomdp` only.",
    )
    prior_cell: str | None = Field(
        None,
        pattern=r"^\s*\d+\s*,\s*\d+\s*$",
        description="`col,row` of the face's cell in the previous frame; like `prior_box` "
        "when only the cell is known.",
    )


class VisualizeParams(DetectParams):
    """:class:`DetectParams` plus what to draw."""

    reconstruction: bool = Field(
        True,
        description="Put the foveal reconstruction (what the eye actually saw) beside the "
        "image (`mipomdp` only).",
    )


# --------------------------------------------------------------------------- responses


class Box(_Frozen):
    """A rectangle in image pixels: top-left corner and size."""

    x: int
    y: int
    w: int
    h: int


class Point(_Frozen):
    """A point in image pixels (x = column, y = row)."""

    x: float
    y: float


class Cell(_Frozen):
    """A cell of the 21 x 21 grid (0-based)."""

    col: int
    row: int


class FaceOut(_Frozen):
    """A found face."""

    box: Box
    center: Point
    cell: Cell
    probability: float = Field(description="Probability that a real face is within 1.5 cells of `cell` "
                               "(calibrated when the model has a calibration; method=full: the cell's share of box scores).")

    @classmethod
    def from_engine(cls, f: Face) -> "FaceOut":
        return cls(
            box=Box(x=f.box.x, y=f.box.y, w=f.box.w, h=f.box.h),
            center=Point(x=f.center[0], y=f.center[1]),
            cell=Cell(col=f.cell[0], row=f.cell[1]),
            probability=f.probability,
        )


class TrackedFaceOut(FaceOut):
    """A face followed from frame to frame (``/v1/track``)."""

    track_id: int = Field(description="The same number for the same face from frame to frame (by box overlap).")


class TrackFrame(_Frozen):
    """One answer of ``/v1/track``: one per binary frame received, in the order received."""

    index: int = Field(description="0-based number of the frame on this connection.")
    skipped: bool = Field(False, description="The server could not take this frame in time (see `reason`): no faces.")
    reason: str | None = Field(None, description="Why a frame was skipped or failed: `late` (a newer frame "
                               "arrived while it waited), `rate`, `too_large`, `busy`, or an error code.")
    mode: str | None = Field(None, description="`acquire` (whole-frame search), `track` (looks near the last "
                             "face), `reacquire` (both) or `predict` (with `look_every` > 1: no look, the faces "
                             "moved on at their last velocity).")
    width: int | None = None
    height: int | None = None
    ms: float | None = Field(None, description="Decode and tracking time of this frame on the server.")
    faces: list[TrackedFaceOut] = Field(default_factory=list)


class PatchOut(_Frozen):
    """One patch of a fixation: pixel rectangle and side in grid cells."""

    x: int
    y: int
    w: int
    h: int
    cells: int


class FixationOut(_Frozen):
    """One fixation of the search trace."""

    index: int
    cell: Cell
    center: Point
    patches: list[PatchOut] = Field(description="Concentric patches, largest first.")
    detections: int = Field(description="Raw detector boxes in this fixation's patches.")
    max_probability: float = Field(description="Largest posterior after the update.")
    entropy: float = Field(description="Belief entropy after the update, nats.")
    ms: float = Field(description="Wall time since the search began, ms.")
    belief: list[list[float]] = Field(
        default_factory=list,
        exclude_if=lambda b: not b,
        description="Posterior of each face cell after the update, `belief[row][col]`; "
        "only when the request asked for `belief=true`.",
    )

    @classmethod
    def from_engine(cls, f: Fixation) -> "FixationOut":
        return cls(
            index=f.index,
            cell=Cell(col=f.cell[0], row=f.cell[1]),
            center=Point(x=f.center[0], y=f.center[1]),
            patches=[
                PatchOut(x=p.rect.x, y=p.rect.y, w=p.rect.w, h=p.rect.h, cells=p.cells)
                for p in f.patches
            ],
            detections=f.detections,
            max_probability=f.max_probability,
            entropy=f.entropy,
            ms=f.ms,
            belief=[list(row) for row in f.belief],
        )


class ImageInfo(_Frozen):
    """The uploaded image, after its EXIF orientation was applied."""

    width: int
    height: int
    format: str = Field(description="Decoded format, e.g. `JPEG`.")
    frames: int = Field(1, description="Images in the file; only the first is searched.")
    orientation: int = Field(1, description="EXIF orientation that was applied (1 = none).")


class Timings(_Frozen):
    """Where the time went, ms."""

    decode_ms: float
    search_ms: float
    total_ms: float = Field(description="From the request reaching the route to the response.")


class ModelRef(_Frozen):
    """The model that answered and the detector backend it was fitted for."""

    name: str
    version: str = Field(description="A hash of everything that decides the model's answers (tables, policy kernel, "
                         "probability calibration, fovea, detector, \"no face\" prior).")
    detector: DetectorName = Field(
        "haar", description="The detector backend that searched (`haar`, `cnn`)."
    )


class DetectResponse(_Frozen):
    """The answer of `POST /v1/detect`."""

    faces: list[FaceOut] = Field(description="Found faces, most probable first; [] for none.")
    image: ImageInfo
    no_face_probability: float = Field(description="Posterior of \"no face\" after the first search.")
    fixations: list[FixationOut] = Field(description="The trace ([] for `full` or trace=false).")
    n_fixations: int = Field(description="Fixations made (also without a trace).")
    detector_pixels: int = Field(description="Pixels the detector ran on.")
    fallback: bool = Field(False, description="The eye found no face and the full-image scan answered.")
    timings: Timings
    decode_reduction: int = Field(
        1,
        description="The image was decoded at 1/`decode_reduction` of its resolution (1 = "
        "full; 2, 4 or 8 for a JPEG searched with `method=mipomdp`, `fallback=none` by a "
        "model whose glimpses never need more). Coordinates and `image` are always in "
        "full-resolution pixels.",
    )
    method: Method
    model: ModelRef

    @classmethod
    def from_engine(
        cls,
        result: SearchResult,
        image: ImageInfo,
        timings: Timings,
        model: ModelRef,
        decode_reduction: int = 1,
    ) -> "DetectResponse":
        return cls(
            faces=[FaceOut.from_engine(f) for f in result.faces],
            image=image,
            no_face_probability=result.no_face_probability,
            fixations=[FixationOut.from_engine(f) for f in result.fixations],
            n_fixations=result.n_fixations,
            detector_pixels=result.detector_pixels,
            fallback=result.fallback,
            timings=timings,
            decode_reduction=decode_reduction,
            method=result.method,  # type: ignore[arg-type]
            model=model,
        )


class Status(_Frozen):
    """`/healthz` and `/readyz`."""

    status: str
    detail: dict[str, Any] = Field(default_factory=dict)


class ServedDetector(_Frozen):
    """A detector backend this server serves, with its model."""

    model: ModelRef
    detector: dict[str, Any] = Field(description="The backend's parameters (the model's detector spec).")
    default: bool = Field(description="The backend of requests that name none.")


class Info(_Frozen):
    """`GET /v1/info`: what this server runs and accepts."""

    model: dict[str, Any] = Field(description="The default detector's model.")
    detector: dict[str, Any] = Field(description="The default detector's parameters.")
    detectors: dict[str, ServedDetector] = Field(
        default_factory=dict, description="The served detector backends, by name."
    )
    default_detector: str = Field("haar", description="The backend of requests that name none.")
    unavailable_detectors: dict[str, str] = Field(
        default_factory=dict,
        description="Known backends this server does not serve, each with why and how to enable it.",
    )
    grid: dict[str, Any]
    limits: dict[str, Any]
    methods: list[str]
    policies: list[str]
    versions: dict[str, str]


class ErrorDetail(_Frozen):
    code: str = Field(description="Stable machine-readable code, e.g. `image_too_large`.")
    message: str = Field(description="Human-readable explanation.")
    details: list[dict[str, Any]] | None = Field(
        None, exclude_if=lambda v: v is None, description="Per-field problems of a `validation_error`."
    )
    request_id: str | None = Field(
        None, exclude_if=lambda v: v is None,
        description="The request's `X-Request-ID` (absent in a batch's per-image errors).",
    )


class ErrorResponse(_Frozen):
    """Every error: `{"error": {"code": ..., "message": ...}}`."""

    error: ErrorDetail


class BatchItem(_Frozen):
    """One image's answer in `POST /v1/detect/batch`: its `result` (status 200) or its
    `error` (a 4xx/5xx status, the code and message `/v1/detect` would have answered)."""

    index: int = Field(description="Position of the image in the request, from 0.")
    id: str | None = Field(
        None, exclude_if=lambda v: v is None,
        description="The image's `id` (JSON) or file name (multipart), when it had one.",
    )
    status: int = Field(description="200, or the HTTP status `/v1/detect` would have answered.")
    result: DetectResponse | None = Field(None, exclude_if=lambda v: v is None)
    error: ErrorDetail | None = Field(None, exclude_if=lambda v: v is None)


class BatchResponse(_Frozen):
    """The answer of `POST /v1/detect/batch`: one item per image, in request order."""

    results: list[BatchItem]
    failed: int = Field(description="Images whose status is not 200.")
