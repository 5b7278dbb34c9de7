"""Helpers of the API tests: image encoding, the real engine with a scripted test detector,
settings, error checks."""

from __future__ import annotations

import io
import struct
import threading
import zlib
from dataclasses import dataclass, field
from typing import ClassVar

import cv2
import numpy as np
from PIL import Image

from service.engine.backend import Backend
from service.eye.detectors import DetectorSpec
from service.eye.fovea import FoveaOptions
from service.eye.grid import GRID_SIZE
from service.eye.model import untrained_model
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


WHITE = 255
"""The level of :class:`SquareDetector`'s "faces"."""


@dataclass
class DetectorControl:
    """Scripts a :class:`SquareDetector` once the app has started (``armed``): make its
    calls wait on ``gate`` or raise ``error``; counts the armed calls."""

    error: Exception | None = None
    gate: threading.Event | None = None
    calls: int = 0
    armed: bool = False

    def backend(self, grid: int = GRID_SIZE) -> Backend:
        """The real engine on :func:`square_model` with a detector scripted by ``self``."""
        return Backend(square_model(self, grid))

    def backends(self) -> dict[str, Backend]:
        """``{"haar": backend()}``: served as the default detector."""
        return {"haar": self.backend()}


@dataclass(frozen=True)
class SquareSpec(DetectorSpec):
    """The test backend: a :class:`SquareDetector` scripted by ``control``."""

    name: ClassVar[str] = "square"
    takes_scale_factor: ClassVar[bool] = True
    control: DetectorControl | None = field(default=None, compare=False)
    scale_factor: float = 1.1

    def build(self) -> "SquareDetector":
        return SquareDetector(self.control or DetectorControl())

    def describe(self) -> dict:
        return {"name": self.name, "scale_factor": self.scale_factor}


class SquareDetector:
    """A real (if simple) detector backend for tests: every white (255) square of at least
    its window is a "face", reported as ``min_votes`` boxes so the full scan's vote rule
    accepts it."""

    min_votes = 3
    window = (8, 8)

    def __init__(self, control: DetectorControl) -> None:
        self.control = control

    def detect_scored(self, gray: np.ndarray, min_size: int = 0, max_size: int = 0) -> tuple[np.ndarray, np.ndarray]:
        ctl = self.control
        if ctl.armed:
            ctl.calls += 1
            if ctl.gate is not None:
                ctl.gate.wait()
            if ctl.error is not None:
                raise ctl.error
        n, _, stats, _ = cv2.connectedComponentsWithStats((gray == WHITE).astype(np.uint8))
        boxes = [s[:4] for s in stats[1:n] if min(s[2], s[3]) >= self.window[0] and (not max_size or max(s[2], s[3]) <= max_size)]
        out = np.array([b for b in boxes for _ in range(self.min_votes)], np.int32).reshape(-1, 4)
        return out, np.ones(len(out))


def square_model(control: DetectorControl, grid: int = GRID_SIZE):
    """An :class:`~service.eye.model.EyeModel` whose tables say "a count is a face there,
    no count is none" (strong, made-up evidence), with a :class:`SquareDetector`."""
    fovea = FoveaOptions()
    tables = np.ones((2, grid, grid, fovea.n_symbols))
    tables[0, :, :, 0] = 10_000.0  # no face: almost never a count
    tables[1, :, :, 1:] = 10.0  # a face: counts are likely
    return untrained_model(tables, fovea, SquareSpec(control=control), name="square")


def square_image(width: int, height: int, square: tuple[int, int, int]) -> Image.Image:
    """A black ``width x height`` image with a white square ``(x, y, side)``."""
    im = np.zeros((height, width), np.uint8)
    x, y, side = square
    im[y : y + side, x : x + side] = WHITE
    return Image.fromarray(im)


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
