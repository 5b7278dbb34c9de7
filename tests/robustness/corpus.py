"""The bad (and odd) inputs of the robustness suite, each with the answer it must get.

Everything is made in code (or read from the GENKI dataset beside the repo when it is
there): no image files are stored in the repository.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from PIL import Image

GENKI = Path(__file__).resolve().parents[3] / "shared" / "datasets" / "genki_szsl" / "images"


def encode(im: Image.Image, fmt: str, **kw) -> bytes:
    """``im`` saved in ``fmt``."""
    buf = io.BytesIO()
    im.save(buf, fmt, **kw)
    return buf.getvalue()


def photo() -> Image.Image:
    """An RGB photo of a face: GENKI's first image if the dataset is there, else a
    generated face-like picture (192 x 180)."""
    first = GENKI / "file0001.jpg"
    if first.is_file():
        with Image.open(first) as im:
            return im.convert("RGB")
    rng = np.random.default_rng(0)
    small = rng.integers(40, 200, (12, 12, 3), dtype=np.uint8)
    im = Image.fromarray(small).resize((192, 180), Image.Resampling.BICUBIC)
    from PIL import ImageDraw

    d = ImageDraw.Draw(im)
    d.ellipse((60, 40, 132, 140), fill=(200, 170, 150))
    d.ellipse((75, 70, 90, 80), fill=(30, 30, 30))
    d.ellipse((102, 70, 117, 80), fill=(30, 30, 30))
    d.rectangle((85, 110, 107, 116), fill=(120, 50, 50))
    return im


def png_header_only(width: int, height: int) -> bytes:
    """A PNG that declares ``width x height`` pixels but carries almost none."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def png16(width: int = 96, height: int = 72) -> bytes:
    """A 16-bit grayscale PNG (a gradient over the whole 0..65535 range)."""
    a = np.linspace(0, 65535, width * height).reshape(height, width).astype(np.uint16)
    return encode(Image.fromarray(a), "PNG")


def exif_rotated(orientation: int) -> bytes:
    """The photo stored sideways/upside down with the EXIF orientation that rights it."""
    im = photo().resize((96, 72))
    stored = {3: im.transpose(Image.Transpose.ROTATE_180),
              6: im.transpose(Image.Transpose.ROTATE_90),
              8: im.transpose(Image.Transpose.ROTATE_270)}[orientation]
    exif = Image.Exif()
    exif[0x0112] = orientation
    return encode(stored, "JPEG", quality=90, exif=exif.tobytes())


def animated_gif() -> bytes:
    """A 3-frame animated GIF."""
    frames = [Image.new("L", (64, 48), v) for v in (30, 120, 220)]
    return encode(frames[0], "GIF", save_all=True, append_images=frames[1:], duration=100, loop=0)


@dataclass(frozen=True)
class Case:
    """One input and the answer it must get.

    Attributes
    ----------
    id : str
    data : bytes
    ctype : str
        The Content-Type of a raw upload (the part's type in multipart).
    status : int
    code : str or None
        The error code (``None`` for 200).
    check : callable, optional
        More checks of a 200 body.
    """

    id: str
    data: bytes
    ctype: str
    status: int
    code: str | None = None
    check: Callable[[dict], None] | None = None


def _size(width: int, height: int, orientation: int = 1) -> Callable[[dict], None]:
    def check(body: dict) -> None:
        img = body["image"]
        assert (img["width"], img["height"], img["orientation"]) == (width, height, orientation), img

    return check


def cases() -> list[Case]:
    """The corpus: every bad input of the issue and the odd-but-valid ones."""
    jpeg = encode(photo(), "JPEG", quality=90)
    return [
        Case("zero-bytes", b"", "image/jpeg", 422, "missing_image"),
        Case("text", b"hello, I am not an image\n" * 20, "image/png", 415, "unsupported_media_type"),
        Case("truncated-jpeg", jpeg[: len(jpeg) // 2], "image/jpeg", 422, "corrupt_image"),
        Case("png-declaring-100000x100000", png_header_only(100_000, 100_000), "image/png", 413,
             "image_too_large"),
        Case("1x1", encode(Image.new("RGB", (1, 1)), "PNG"), "image/png", 422, "image_too_small"),
        Case("strip-20000x10", encode(Image.new("L", (20_000, 10), 128), "PNG"), "image/png", 422,
             "image_too_small"),
        Case("png-16-bit", png16(), "image/png", 200, None, _size(96, 72)),
        Case("cmyk-jpeg", encode(photo().resize((96, 72)).convert("CMYK"), "JPEG"), "image/jpeg", 200,
             None, _size(96, 72)),
        Case("animated-gif", animated_gif(), "image/gif", 415, "unsupported_media_type"),
        Case("exif-rotated-3", exif_rotated(3), "image/jpeg", 200, None, _size(96, 72, 3)),
        Case("exif-rotated-6", exif_rotated(6), "image/jpeg", 200, None, _size(96, 72, 6)),
        Case("exif-rotated-8", exif_rotated(8), "image/jpeg", 200, None, _size(96, 72, 8)),
    ]
