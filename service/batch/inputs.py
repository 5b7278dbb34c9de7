"""PATH arguments to image files: files as given, folders walked, globs expanded."""

from __future__ import annotations

import glob
import os
from typing import Iterable

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".gif", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm", ".pnm")
"""What a folder walk or a glob takes as an image (case-insensitive). A file named on the
command line is taken whatever its name: if it is no image, its line says so."""

GLOB_CHARS = set("*?[")


class InputError(ValueError):
    """A PATH argument that names nothing (a typo is an error, not an empty batch)."""


def is_image_name(name: str) -> bool:
    return name.lower().endswith(IMAGE_SUFFIXES)


def _walk(folder: str) -> list[str]:
    found = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        dirs.sort()
        found.extend(os.path.join(root, f) for f in sorted(files) if is_image_name(f) and not f.startswith("."))
    return found


def expand(paths: Iterable[str]) -> list[str]:
    """The image files named by ``paths``, each once, in argument order.

    - a file: taken as it is;
    - a folder: every image file under it (recursively, sorted, hidden files skipped);
    - a glob (``*``, ``?``, ``[``; ``**`` recurses): its matching image files and folders.

    Each path is recorded as written (normalised, e.g. ``a//b/./c.jpg`` -> ``a/b/c.jpg``),
    relative when it was given relative: that string is the ``path`` of its JSON line and
    the key a re-run resumes on.

    Raises
    ------
    InputError
        A path that does not exist, or a glob that matches no image.

    Examples
    --------
    >>> expand([])
    []
    """
    out: list[str] = []
    seen: set[str] = set()

    def add(p: str) -> None:
        p = os.path.normpath(p)
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            out.append(p)

    for arg in paths:
        if os.path.isfile(arg):
            add(arg)
        elif os.path.isdir(arg):
            for f in _walk(arg):
                add(f)
        elif GLOB_CHARS & set(arg):
            matched = 0
            for m in sorted(glob.glob(arg, recursive=True)):
                if os.path.isdir(m):
                    for f in _walk(m):
                        add(f)
                        matched += 1
                elif os.path.isfile(m) and is_image_name(m):
                    add(m)
                    matched += 1
            if not matched:
                raise InputError(f"no image matches {arg!r}")
        else:
            raise InputError(f"no such file or folder: {arg}")
    return out
