"""Drawing a search: the fixation path, the patches and the faces over the image, as PNG.

Pure drawing (OpenCV): it takes the engine's :class:`~service.eye.results.SearchResult`
as it is and only scales its pixel coordinates to the canvas.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..eye.results import SearchResult

PATH_COLOR = (0, 215, 255)
"""BGR: amber fixation path and numbers."""
PATCH_COLOR = (255, 160, 0)
"""BGR: blue-ish patch outlines."""
FACE_COLOR = (60, 220, 60)
"""BGR: green face boxes."""
PATCH_ALPHA = 0.45
"""Opacity of the patch outlines (they overlap a lot)."""


PNG_COMPRESSION = 2
"""zlib level of the picture: on the README's 1029 x 600 trace, 701 kB in 45 ms against
OpenCV's default 874 kB in 34 ms (level 9: 603 kB in 713 ms)."""


def render_png(
    rgb: np.ndarray,
    result: SearchResult,
    reconstruction: np.ndarray | None = None,
    max_side: int = 1600,
) -> bytes:
    """The search drawn over the image (and beside its foveal reconstruction), as PNG.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
        The searched image in RGB, in the coordinates of ``result``.
    result : SearchResult
    reconstruction : (H, W) uint8, optional
        What the eye saw (:func:`service.eye.fovea.reconstruct`); drawn to the right,
        with the same path.
    max_side : int
        Each panel is shrunk so that its longer side is at most this.

    Returns
    -------
    bytes
        A PNG, ``(h, w)`` or ``(h, 2 w + gap)`` pixels.

    Examples
    --------
    >>> from service.eye.results import SearchResult
    >>> r = SearchResult("full", (64, 48), (), (0, 0), 0.0, 1.0, 0.0)
    >>> render_png(np.zeros((48, 64, 3), np.uint8), r)[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    True
    """
    h, w = rgb.shape[:2]
    scale = min(1.0, max_side / max(h, w))
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    panels = [_draw(_resize(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), size), result, scale)]
    if reconstruction is not None:
        rec = cv2.cvtColor(_resize(reconstruction, size), cv2.COLOR_GRAY2BGR)
        panels.append(_draw(rec, result, scale, faces=False))
    if len(panels) == 2:
        gap = np.full((size[1], max(4, size[0] // 100), 3), 255, np.uint8)
        canvas = np.hstack([panels[0], gap, panels[1]])
    else:
        canvas = panels[0]
    ok, buf = cv2.imencode(".png", canvas, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 BGR image
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def _resize(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    if (img.shape[1], img.shape[0]) == size:
        return img.copy()
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def _draw(canvas: np.ndarray, result: SearchResult, scale: float, faces: bool = True) -> np.ndarray:
    """Patches (translucent), path with numbered fixations, faces with probabilities."""
    t = max(1, round(max(canvas.shape[:2]) / 400))
    font = max(0.35, max(canvas.shape[:2]) / 1200)

    def pt(x: float, y: float) -> tuple[int, int]:
        return int(round(x * scale)), int(round(y * scale))

    if result.fixations:
        overlay = canvas.copy()
        for f in result.fixations:
            for p in f.patches:
                r = p.rect
                cv2.rectangle(overlay, pt(r.x, r.y), pt(r.x + r.w - 1, r.y + r.h - 1), PATCH_COLOR, t)
        canvas = cv2.addWeighted(overlay, PATCH_ALPHA, canvas, 1.0 - PATCH_ALPHA, 0.0)
        centers = [pt(*f.center) for f in result.fixations]
        if len(centers) > 1:
            cv2.polylines(canvas, [np.array(centers, np.int32)], False, PATH_COLOR, t, cv2.LINE_AA)
        for f, c in zip(result.fixations, centers):
            cv2.circle(canvas, c, 3 * t, PATH_COLOR, -1, cv2.LINE_AA)
            cv2.putText(canvas, str(f.index + 1), (c[0] + 3 * t, c[1] - 3 * t),
                        cv2.FONT_HERSHEY_SIMPLEX, font, PATH_COLOR, max(1, t // 2), cv2.LINE_AA)
    if faces:
        for face in result.faces:
            b = face.box
            p0, p1 = pt(b.x, b.y), pt(b.x + b.w - 1, b.y + b.h - 1)
            cv2.rectangle(canvas, p0, p1, FACE_COLOR, 2 * t, cv2.LINE_AA)
            cv2.putText(canvas, f"{face.probability:.2f}", (p0[0], max(10, p0[1] - 4 * t)),
                        cv2.FONT_HERSHEY_SIMPLEX, font, FACE_COLOR, max(1, t // 2), cv2.LINE_AA)
    return canvas
