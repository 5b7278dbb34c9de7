"""Runtime settings: every knob of the service, its environment variable and its default.

All variables carry the prefix ``DIGITAL_EYE_`` (``DIGITAL_EYE_PORT=9000``). Fitted
parameters (the observation tables, the kernel, the detector) live in the model's JSON, not
here: these are only the runtime knobs. ``docs/api.md`` has the same table for operators.

Examples
--------
>>> Settings(port=9000).port
9000
>>> Settings().max_body_bytes
20000000
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from .eye.backends import DETECTOR_NAMES
from .eye.grid import GRID_SIZE

ENV_PREFIX = "DIGITAL_EYE_"
"""Prefix of every environment variable read by :class:`Settings`."""

DEFAULT_IMAGE_FORMATS = ("JPEG", "PNG", "BMP", "WEBP", "TIFF")
"""Pillow format names accepted by default. JPEG includes MPO, the multi-picture JPEG many
cameras and phones write (its first picture is the ordinary JPEG). GIF is *not* accepted by
default; add ``GIF`` to the formats to search a GIF's first frame."""
DEFAULT_MAX_PIXELS = 50_000_000
"""Largest ``width * height`` by default, read from the header before decoding."""
DEFAULT_MIN_SIDE = GRID_SIZE
"""Smallest width and height by default: each cell of the 21 x 21 grid needs a pixel."""

API_KEY_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")
"""A name of an API key (``DIGITAL_EYE_API_KEYS=name:key``), as the access log shows it."""

DETECTOR_CACHE_SIZE = 8
"""Detector variants (e.g. ``scale_factor`` values) kept per backend besides the model's own."""

DetectorName = Literal[DETECTOR_NAMES]  # type: ignore[valid-type]
"""One of :data:`~service.eye.backends.DETECTOR_NAMES` (``haar``, ``cnn``), for validation."""

AUTO = "auto"
"""``DIGITAL_EYE_DETECTORS=auto``: haar, plus cnn when its extra is installed and its model loads."""


def _default_threads() -> int:
    return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    """The service's runtime configuration, read from ``DIGITAL_EYE_*`` environment variables.

    Every field below is one variable: the field name upper-cased after the prefix
    (``max_body_bytes`` -> ``DIGITAL_EYE_MAX_BODY_BYTES``). Lists are comma-separated.
    """

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, frozen=True, extra="ignore", env_file=None,
        hide_input_in_errors=True,  # a bad DIGITAL_EYE_API_KEYS must not print the keys
    )

    # --- models and detectors --------------------------------------------------
    model_dir: Path | None = Field(
        None,
        description="Directory of the haar detector's model (model.json, tables.npz, "
        "kernel.npz); unset = the embedded default model (models/genki-haar).",
    )
    cnn_model_dir: Path | None = Field(
        None,
        description="Directory of the cnn detector's model; unset = the embedded "
        "models/genki-cnn.",
    )
    detectors: Annotated[tuple[Literal[(AUTO, *DETECTOR_NAMES)], ...], NoDecode] = Field(  # type: ignore[valid-type]
        (AUTO,),
        description="Detector backends to serve (comma-separated `haar`, `cnn`); `auto` = "
        "haar, plus cnn when the optional extra is installed and its model loads. Naming "
        "cnn requires it: start-up fails if it cannot be served.",
    )
    default_detector: DetectorName = Field(
        "haar", description="The detector of requests that name none; must be served."
    )

    # --- server --------------------------------------------------------------
    host: str = Field("127.0.0.1", description="Address `digital-eye serve` binds to.")
    port: int = Field(8000, ge=0, le=65535, description="Port `digital-eye serve` listens on.")
    workers: int = Field(
        1, ge=1, description="Worker processes of `digital-eye serve` (each loads the model once)."
    )
    ready_dir: Path | None = Field(
        None,
        description="A directory the workers of one server share: each leaves a marker there "
        "once ready, and `/readyz` answers 200 only when `DIGITAL_EYE_WORKERS` of them are "
        "(`digital-eye serve --workers N` makes one). Unset: a worker's readiness is its own.",
    )
    threads: int = Field(
        default_factory=_default_threads,
        ge=1,
        description="Search threads per worker (each keeps its own detector); default: CPU count.",
    )
    native_threads: int = Field(
        1,
        ge=0,
        le=256,
        description="OpenMP and BLAS threads per search thread (the CNN backend's libgomp, "
        "numpy's BLAS): each search thread already runs a search, and their default of one "
        "per core oversubscribes the cores (loadtests/README.md, \"OpenMP\"). 0: the "
        "libraries' default (or OMP_NUM_THREADS).",
    )
    malloc_mmap_threshold: int = Field(
        1024 * 1024,
        ge=0,
        le=32 * 1024 * 1024,
        description="Bytes from which glibc gives a freed buffer straight back to the system "
        "(a fixed mmap threshold; glibc's own rises with each large image, and a worker then "
        "keeps ~120 MB after 12 MP images, loadtests/README.md). 0: leave malloc as it is.",
    )
    max_pending: int = Field(
        64,
        ge=1,
        description="Searches admitted at once per worker (running + queued); beyond this the "
        "service answers 503 `busy` at once instead of queueing without bound.",
    )
    request_timeout_s: float = Field(
        30.0,
        gt=0,
        description="Longest wait for one search; past it the answer is 504 `timeout`.",
    )
    body_timeout_s: float = Field(
        30.0,
        gt=0,
        description="Longest pause between two chunks of an upload; a client that stalls "
        "longer gets 408 `body_timeout` (slow clients never hold a search thread).",
    )
    log_level: Literal["critical", "error", "warning", "info", "debug"] = Field(
        "info", description="Log level of the service and uvicorn."
    )
    api_key: SecretStr | None = Field(
        None,
        description="If set, every /v1/* request must send it in the `X-API-Key` header "
        "(401 otherwise). Off by default. /healthz, /readyz and /metrics stay open.",
    )
    api_keys: Annotated[tuple[SecretStr, ...], NoDecode] = Field(
        (),
        description="Further accepted API keys, comma-separated, each `key` or `name:key` "
        "(a key holding `:` needs a name); any of them, or `api_key`, opens /v1/*. The "
        "access log names the key that was used (`name`, else `key-N`, N its position; "
        "`api_key` is `default`), never the key itself.",
    )
    cors_origins: Annotated[tuple[str, ...], NoDecode] = Field(
        (),
        description="Origins a browser app may call the API from (CORS), comma-separated, "
        "e.g. `https://app.example.com`; `*` = any. Empty (the default) = CORS off.",
    )
    log_format: Literal["json", "plain"] = Field(
        "json",
        description="Format of the service's log lines: `json` (one JSON object per line, "
        "one line per request with its id, route, status and timing) or `plain` text.",
    )

    # --- /v1/track (WebSocket) ----------------------------------------------------
    track_max_fps: float = Field(
        60.0, gt=0.0, description="Frames per second one /v1/track connection may send (bursts of "
        "up to one second's frames); more are answered `skipped` (`rate`).",
    )
    track_idle_timeout_s: float = Field(
        30.0, gt=0.0, description="A /v1/track connection that sends nothing for this long is closed.",
    )
    track_queue_frames: int = Field(
        1, ge=1, le=8, description="Frames one /v1/track connection may have waiting while one is tracked; "
        "a frame pushed out by a newer one is answered `skipped` (`late`). More absorb a slow frame (a "
        "whole-frame search) at the price of latency.",
    )
    track_sweeps: Literal["model", "finer"] = Field(
        "model", description="While /v1/track follows no face: `model` sweeps at the model's resolution "
        "(about 13 ms a frame at 720p, so a 30 frames/s stream keeps up) and a new scene is not scanned whole; "
        "`finer` finds more small faces, for slower streams: finer sweeps at 40-50 ms a frame, and a full scan "
        "(150-200 ms at 720p) of a cut frame whose glimpse sees no face (the CNN tracker's own settings since "
        "the eleventh session keep that scan with the model's sweeps) (docs/tracking.md, \"Finer sweeps\", "
        "\"A new scene scanned whole\").",
    )
    track_reacquire: Literal["same_frame", "next_frame"] = Field(
        "same_frame", description="When /v1/track's look loses the followed face: `same_frame` searches the "
        "whole frame at once (that frame then costs a look and a whole-frame search, 70-80 ms at 720p); "
        "`next_frame` answers the frame without a face and searches the whole next frame, so no frame pays "
        "for both (on a training clip at 30 frames/s: over two runs 40 late frames fell to 4, but 3 fewer "
        "faces were found in each; docs/tracking.md, \"A lost face's search on the next frame\").",
    )
    track_scan_scale: float = Field(
        0.0, ge=0.0, le=1.0, description="With `track_sweeps=model`: 0 (the default) never scans a /v1/track "
        "frame whole; a scale in (0, 1] scans a new scene (the first frame, a cut) whose glimpse finds no face "
        "with the detector on the frame resized by it (at 720p 181 ms at 1, 79 ms at 0.75), so a small face is "
        "found at the cut, at the price of frames answered `late` behind the scan (on a training clip at 30 "
        "frames/s: 0.03 more of the faces found, 89 more frames late per run); every frame is then decoded "
        "in full (docs/tracking.md, \"A new scene scanned whole, in the stream\").",
    )

    # --- input limits ------------------------------------------------------------
    max_body_bytes: int = Field(
        20_000_000, ge=1, description="Largest request body, bytes (413 `payload_too_large`)."
    )
    max_pixels: int = Field(
        DEFAULT_MAX_PIXELS,
        ge=1,
        description="Largest image, width x height as declared in its header, checked before "
        "decoding (413 `image_too_large`).",
    )
    min_side: int = Field(
        DEFAULT_MIN_SIDE,
        ge=1,
        description="Smallest width and height in pixels (422 `image_too_small`); the grid "
        "is 21 x 21, so each cell needs a pixel.",
    )
    image_formats: Annotated[tuple[str, ...], NoDecode] = Field(
        DEFAULT_IMAGE_FORMATS,
        description="Accepted image formats (Pillow names, comma-separated); others answer 415.",
    )

    # --- search limits and defaults ---------------------------------------------------
    max_fixations_limit: int = Field(
        441, ge=1, description="Largest `max_fixations` a request may ask for (21 x 21 cells)."
    )
    max_faces_limit: int = Field(16, ge=1, description="Largest `max_faces` a request may ask for.")
    default_deadline_ms: float | None = Field(
        None,
        gt=0,
        description="`deadline_ms` for requests that give none; unset = no deadline (answers "
        "then depend only on the image and options, never on load).",
    )
    max_deadline_ms: float | None = Field(
        None, gt=0, description="Largest `deadline_ms` a request may ask for; unset = no cap."
    )
    detector_cache: int = Field(
        DETECTOR_CACHE_SIZE,
        ge=1,
        description="Distinct detector specs (e.g. `scale_factor` values) kept per worker.",
    )
    visualize_max_side: int = Field(
        1600, ge=64, description="Longest side of the image drawn by /v1/detect/visualize."
    )
    max_batch_images: int = Field(
        16, ge=1, description="Most images in one `POST /v1/detect/batch` (422 `too_many_images`)."
    )
    max_batch_bytes: int = Field(
        50_000_000,
        ge=1,
        description="Largest body of `POST /v1/detect/batch`, bytes (413 `payload_too_large`); "
        "each of its images is also held to `max_body_bytes`.",
    )

    @field_validator("detectors", mode="before")
    @classmethod
    def _split_detectors(cls, v: object) -> object:
        if isinstance(v, str):
            v = [p.strip() for p in v.split(",") if p.strip()]
        if isinstance(v, (list, tuple)):
            names = [str(s).lower() for s in v]
            return tuple(dict.fromkeys(names))  # duplicates dropped, order kept
        return v

    @model_validator(mode="after")
    def _check_detectors(self) -> "Settings":
        if not self.detectors:
            raise ValueError(f"detectors: name at least one of {', '.join(DETECTOR_NAMES)} (or {AUTO})")
        if AUTO in self.detectors and len(self.detectors) > 1:
            raise ValueError(f"detectors: {AUTO!r} stands alone, got {','.join(self.detectors)!r}")
        if AUTO not in self.detectors and self.default_detector not in self.detectors:
            raise ValueError(
                f"default_detector {self.default_detector!r} is not among the served "
                f"detectors {','.join(self.detectors)!r}"
            )
        return self

    def requested_detectors(self) -> tuple[str, ...] | None:
        """The backends the operator named, or ``None`` for ``auto``.

        Examples
        --------
        >>> Settings(detectors="haar,cnn").requested_detectors()
        ('haar', 'cnn')
        >>> Settings().requested_detectors() is None
        True
        """
        return None if self.detectors == (AUTO,) else tuple(self.detectors)

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, v: object) -> object:
        if isinstance(v, str):
            v = [p.strip() for p in v.split(",") if p.strip()]
        if isinstance(v, (list, tuple)):
            return tuple(str(o).rstrip("/") for o in v)
        return v

    @field_validator("api_keys", mode="before")
    @classmethod
    def _split_keys(cls, v: object) -> object:
        if isinstance(v, str):
            v = [p.strip() for p in v.split(",") if p.strip()]
        if isinstance(v, (list, tuple)):
            for k in v:
                text = k.get_secret_value() if isinstance(k, SecretStr) else str(k)
                name, sep, key = text.partition(":")
                if sep and (not key or not API_KEY_NAME.fullmatch(name)):
                    raise ValueError(
                        "api_keys: each entry is `key` or `name:key` with a name of letters, "
                        "digits, `_.-` (at most 64) and a non-empty key"
                    )
        return v

    def api_key_list(self) -> tuple[tuple[str, str], ...]:
        """Every accepted API key as ``(name, key)``: ``api_key`` as ``default``, then
        ``api_keys`` by their ``name:`` or as ``key-N`` (N from 1).

        Examples
        --------
        >>> Settings(api_key="a", api_keys="b,ci:c").api_key_list()
        (('default', 'a'), ('key-2', 'b'), ('ci', 'c'))
        """
        keys = [("default", self.api_key.get_secret_value())] if self.api_key else []
        for i, k in enumerate(self.api_keys, start=len(keys) + 1):
            name, sep, key = k.get_secret_value().partition(":")
            keys.append((name, key) if sep else (f"key-{i}", name))
        return tuple(keys)

    @field_validator("image_formats", mode="before")
    @classmethod
    def _split_formats(cls, v: object) -> object:
        if isinstance(v, str):
            v = [s for s in (p.strip() for p in v.split(",")) if s]
        if isinstance(v, (list, tuple)):
            return tuple(str(s).upper() for s in v)
        return v


def settings_table() -> list[tuple[str, str, str]]:
    """``(env var, default, description)`` for every setting, for the docs.

    Examples
    --------
    >>> ("DIGITAL_EYE_PORT", "8000", "Port `digital-eye serve` listens on.") in settings_table()
    True
    """
    rows = []
    for name, f in Settings.model_fields.items():
        if f.default_factory is not None:
            default = "CPU count" if name == "threads" else repr(f.default_factory())
        elif f.default is None:
            default = "unset"
        elif isinstance(f.default, tuple):
            default = ",".join(f.default)
        else:
            default = str(f.default)
        rows.append((ENV_PREFIX + name.upper(), default, f.description or ""))
    return rows
