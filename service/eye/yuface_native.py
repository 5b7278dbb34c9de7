"""libfacedetection's own C entry point, called through :mod:`ctypes` so that the GIL is released.

The ``yuface`` wheel's compiled ``detect`` holds Python's GIL for the whole CNN pass
(measured: two threads calling it take as long as one thread making both calls), so while
the CNN runs no other thread of the process can run -- not the service's event loop
receiving the next video frame, not a second request on the other core. The library the
wheel ships beside it, ``libfacedetection.so``, exports the C++ function

    int *facedetect_cnn(unsigned char *result_buffer, unsigned char *bgr, int width, int height, int step)

and ctypes releases the GIL around every foreign call. Its rows are yuface's rows (the
first 15 columns; tested in ``tests/eye/test_yuface_native.py``): per face, the score in
percent, the box ``x, y, w, h`` and five landmarks.
"""

from __future__ import annotations

import ctypes
import functools
import importlib
import threading
from pathlib import Path
from typing import Callable

import numpy as np

SYMBOL = "_Z14facedetect_cnnPhS_iii"
"""``facedetect_cnn(unsigned char*, unsigned char*, int, int, int)``, as the C++ compiler names it."""
RESULT_BYTES = 0x9000
"""The result buffer libfacedetection asks for (``DETECT_BUFFER_SIZE``)."""
ROW = 16
"""int16 values per face in the result buffer."""
COLUMNS = 15
"""Of them, the ones that mean something: score, box (4), landmarks (10)."""

Detect = Callable[[np.ndarray], np.ndarray]

_FIRST_CALL = threading.Lock()
"""Held while the library is loaded and called for the first time (it sets its weights up
on that call, unguarded), so that no thread gets the function before that is done."""


@functools.lru_cache(maxsize=1)
def native_detect() -> Detect | None:
    """The CNN called without the GIL: ``detect(bgr)`` with ``bgr`` ``(H, W, 3) uint8``
    gives ``(m, 15) int32`` rows; ``None`` when the installed yuface ships no such library
    (the caller then uses ``yuface``'s own ``detect``)."""
    with _FIRST_CALL:
        return _load()


def _load() -> Detect | None:
    try:
        package = importlib.import_module("yuface")
        lib = ctypes.CDLL(str(Path(package.__file__).parent / "libfacedetection.so"))
        fn = getattr(lib, SYMBOL)
    except (ImportError, OSError, AttributeError):
        return None
    fn.restype = ctypes.POINTER(ctypes.c_int)
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]

    def detect(bgr: np.ndarray) -> np.ndarray:
        bgr = np.ascontiguousarray(bgr, np.uint8)
        if bgr.ndim != 3 or bgr.shape[2] != 3:
            raise ValueError(f"the CNN takes (H, W, 3) BGR pixels, got shape {bgr.shape}")
        out = np.empty(RESULT_BYTES, np.uint8)  # one buffer per call: callers may be on several threads
        n = fn(out.ctypes.data, bgr.ctypes.data, bgr.shape[1], bgr.shape[0], bgr.strides[0])[0]
        rows = np.frombuffer(out, np.int16, count=2 + ROW * n)[2:].reshape(n, ROW)
        return rows[:, :COLUMNS].astype(np.int32)

    detect(np.zeros((32, 32, 3), np.uint8))  # the first call, under the lock
    return detect
