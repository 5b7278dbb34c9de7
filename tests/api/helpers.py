"""Helpers of the API tests: image encoding, a scripted fake engine, settings, error checks."""

from __future__ import annotations

import io
import struct
import threading
import zlib
from dataclasses import dataclass, field

import numpy as np
from PIL import Image

from service.api.engine import Engine
from service.eye.detectors import DetectorSpec
from service.eye.grid import Rect
from service.eye.results import Face, Fixation, Patch, SearchResult
from service.settings import Settings


def encode(im: Image.Image, fmt: str = "PNG", **kw) -> bytes:
    """``im`` saved to bytes in ``fmt``."""
    buf = io.BytesIO()
    im.save(buf, fmt, **kw)
    return buf.getvalue()


def png_header_only(width: int, height: int) -> bytes:
    """A PNG that declares ``width x height`` 8-bit gray pixels but carries almost none
    (a decompression bomb's header: only a header-first check can refuse it cheaply)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"\0" * 64))
        + chunk(b"IEND", b"")
    )


def gray_image(width: int, height: int, level: int = 128) -> Image.Image:
    return Image.new("L", (width, height), level)


@dataclass(frozen=True)
class FakeFovea:
    def to_dict(self) -> dict:
        return {"scales": [21, 15, 9, 3]}


@dataclass(frozen=True)
class FakeModel:
    """Just the attributes of an EyeModel the API reads."""

    name: str = "fake"
    version: str = "0"
    grid_size: int = 21
    detector: DetectorSpec = DetectorSpec()
    fovea: FakeFovea = FakeFovea()
    no_face_prior: float = 0.5
    provenance: dict = field(default_factory=dict)


def fake_result(gray: np.ndarray, method: str = "mipomdp", faces: bool = True) -> SearchResult:
    """A fixed, plausible result in the pixels of ``gray``."""
    h, w = gray.shape
    box = Rect(w // 4, h // 4, w // 2, h // 2)
    face = Face(box=box, center=(w / 2, h / 2), cell=(10, 10), probability=0.9)
    fix = Fixation(
        index=0,
        cell=(10, 10),
        center=(w / 2, h / 2),
        patches=(Patch(Rect(0, 0, w, h), 21), Patch(box, 9)),
        detections=3,
        max_probability=0.9,
        entropy=0.5,
        ms=1.0,
    )
    return SearchResult(
        method=method,
        image_size=(w, h),
        faces=(face,) if faces else (),
        map_cell=(10, 10),
        map_probability=0.9 if faces else 0.1,
        no_face_probability=0.1 if faces else 0.9,
        entropy=0.5,
        fixations=(fix,) if method == "mipomdp" else (),
        n_fixations=1 if method == "mipomdp" else 0,
        search_ms=1.0,
        detector_pixels=w * h // 2,
    )


@dataclass
class FakeEngineControl:
    """Scripts the fake engine: what the next searches do."""

    faces: bool = True
    error: Exception | None = None
    gate: threading.Event | None = None
    calls: int = 0
    self_test_done: bool = False

    def search(self, gray, model, detector, options) -> SearchResult:
        return self._run(gray, "mipomdp")

    def full_scan(self, gray, model, detector, max_faces: int = 1) -> SearchResult:
        return self._run(gray, "full")

    def _run(self, gray: np.ndarray, method: str) -> SearchResult:
        if not self.self_test_done:  # the start-up self-test always passes
            if method == "full":
                self.self_test_done = True
            return fake_result(gray, method)
        self.calls += 1
        if self.gate is not None:
            self.gate.wait()
        if self.error is not None:
            raise self.error
        return fake_result(gray, method, self.faces)

    def engine(self) -> Engine:
        return Engine(
            model=FakeModel(),
            search=self.search,
            full_scan=self.full_scan,
            reconstruct=lambda gray, model, result: np.full_like(gray, 127),
        )


def settings(**kw) -> Settings:
    """Settings for tests: 2 search threads, a 600 s request timeout, the rest default."""
    # A generous timeout: on a loaded shared machine 32 queued searches may take long,
    # and a 504 there would be the machine's fault, not the code's.
    return Settings(**{"threads": 2, "request_timeout_s": 600.0, **kw})


def assert_error(r, status: int, code: str) -> dict:
    """The response is the JSON error envelope with this status and code."""
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/json")
    body = r.json()
    assert set(body) == {"error"}, body
    assert body["error"]["code"] == code, body
    assert isinstance(body["error"]["message"], str) and body["error"]["message"]
    assert "Traceback" not in r.text
    return body["error"]
