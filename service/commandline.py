"""Command-line helpers shared by the ``digital-eye`` subcommands of several packages.

- :func:`command_line` and :func:`relative_path`: what a command records about itself in
  provenance and result JSON, with paths relative to the current folder (issue 11, item 8:
  no committed file carries the absolute paths of the machine it was made on).
- :func:`add_search_arguments` and :func:`search_options`: the search options of
  ``detect``, ``evaluate``, ``calibrate``, ``sweep`` and ``benchmark``, parsed one way.
- :func:`parse_size`: ``WIDTHxHEIGHT`` option values.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import sys
from typing import Sequence

from .eye.results import FALLBACKS, POLICIES, SearchOptions

PROGRAM = "digital-eye"
"""The name a recorded command line starts with."""


def relative_path(path: str | os.PathLike, base: str | os.PathLike | None = None) -> str:
    """``path`` as it should be recorded: relative paths unchanged, absolute ones relative to ``base``.

    Parameters
    ----------
    path : str or path-like
    base : str or path-like, optional
        The folder the recorded path is relative to (default: the current folder, where the
        command was run and where it can be run again).

    Returns
    -------
    str
        ``str(path)`` if it is relative; else ``os.path.relpath(path, base)``, e.g.
        ``../shared/datasets/genki_szsl`` for a dataset beside the repository.
    """
    text = os.fspath(path)
    if not os.path.isabs(text):
        return text
    return os.path.relpath(text, os.getcwd() if base is None else os.fspath(base))


def _relative_argument(arg: str, base: str | os.PathLike | None) -> str:
    """One argument with an absolute path in it made relative: ``/a/b``, ``--opt=/a/b`` or
    ``NAME=/a/b`` (``benchmark --model cnn=FOLDER``)."""
    if os.path.isabs(arg):
        return relative_path(arg, base)
    head, sep, tail = arg.partition("=")
    if sep and os.path.isabs(tail):
        return f"{head}={relative_path(tail, base)}"
    return arg


def command_line(argv: Sequence[str] | None = None, base: str | os.PathLike | None = None,
                 program: str = PROGRAM) -> str:
    """The command being run, as one shell-quoted line for provenance and result JSON.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name (default: ``sys.argv[1:]``).
    base : str or path-like, optional
        Absolute paths among the arguments are recorded relative to this folder (default:
        the current folder), so the line can be run again from there and carries no
        absolute path of this machine.
    program : str
        What runs them (default ``digital-eye``; a script's ``python scripts/NAME.py``).

    Returns
    -------
    str
        e.g. ``digital-eye evaluate --data ../shared/datasets/genki_szsl --folds 7``.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join([program, *(shlex.quote(_relative_argument(a, base)) for a in args)])


def add_search_arguments(p: argparse.ArgumentParser) -> None:
    """Add the search options (see :class:`~service.eye.results.SearchOptions`) to ``p``."""
    p.add_argument("--policy", choices=POLICIES, default=SearchOptions.policy, help=f"fixation policy (default: {SearchOptions.policy})")
    p.add_argument("--confidence", type=float, default=None, help="stop when the top posterior reaches this")
    p.add_argument("--max-fixations", type=int, default=SearchOptions.max_fixations)
    p.add_argument("--no-repeat-stop", action="store_true", help="do not stop at the first repeated fixation")
    p.add_argument("--inhibit-return", action="store_true", help="never fixate a cell twice (pick the best unvisited cell)")
    p.add_argument("--deadline-ms", type=float, default=None)
    p.add_argument("--max-faces", type=int, default=SearchOptions.max_faces)
    p.add_argument("--sample", action="store_true", help="sample fixations from the softmax policy")
    p.add_argument("--fallback", choices=FALLBACKS, default=SearchOptions.fallback, help="scan the whole image when the eye finds no face")
    p.add_argument("--refine", action="store_true", help="foveal refinement: one sharp look at the found face sets its box and cell")


def search_options(args: argparse.Namespace, seed: int | None = None) -> SearchOptions:
    """The :class:`~service.eye.results.SearchOptions` of parsed :func:`add_search_arguments`.

    Parameters
    ----------
    args : argparse.Namespace
    seed : int, optional
        Seed of random and sampled policies.

    Returns
    -------
    SearchOptions
        Without a fixation trace (``trace=False``).
    """
    return SearchOptions(
        policy=args.policy,
        sample=args.sample,
        stop_on_repeat=not args.no_repeat_stop,
        inhibit_return=args.inhibit_return,
        confidence=args.confidence,
        max_fixations=args.max_fixations,
        deadline_ms=args.deadline_ms,
        max_faces=args.max_faces,
        fallback=args.fallback,
        refine=args.refine,
        seed=seed,
        trace=False,
    )


MIN_FRAME_SIDE = 64
"""Default smallest side (px) :func:`parse_size` accepts."""


def parse_size(text: str, min_side: int = MIN_FRAME_SIDE, option: str = "--size") -> tuple[int, int]:
    """``"1920x1080"`` -> ``(1920, 1080)``.

    Parameters
    ----------
    text : str
        ``WIDTHxHEIGHT`` (``x`` or ``X``, spaces allowed around the numbers).
    min_side : int
        Smallest accepted side in pixels.
    option : str
        The option's name, for the error message.

    Returns
    -------
    (int, int)
        ``(width, height)``.

    Raises
    ------
    ValueError
        Naming ``option``, if ``text`` is malformed or a side is below ``min_side``.
    """
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"{option} must be WIDTHxHEIGHT, e.g. 1920x1080, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < min_side or h < min_side:
        raise ValueError(f"{option} {w}x{h} is too small: each side must be at least {min_side} px")
    return w, h


def limit_threads(n: int) -> None:
    """Run single-threaded (``n = 1``) or on ``n`` threads, for benchmarks whose headline is
    per-core speed: OpenCV's pool (``cv2.setNumThreads``) and the OpenMP and BLAS pools
    (:func:`~service.engine.native_threads.limit_native_threads`: the ones already loaded,
    and ``OMP_NUM_THREADS`` for OpenMP runtimes loaded later, e.g. the CNN backend's
    libgomp when its detector is built). Setting only the environment variable after
    numpy and OpenCV are imported would change nothing for them.
    """
    import cv2

    from .engine.native_threads import limit_native_threads

    cv2.setNumThreads(n)
    limit_native_threads(n)
