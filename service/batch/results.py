"""The JSON-lines results file: what a previous run finished, and appending to it.

A line is written whole (one ``write`` of ``json + "\\n"``) and flushed at least every
second, so a run that is killed leaves at most its last line cut short; the next run drops
that partial line and goes on after the complete ones. Lines appear in the order images
finish, not the order of the arguments: each carries its ``path``.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO


class ResultsError(ValueError):
    """The results file cannot be resumed as asked (another model or method wrote it)."""


@dataclass
class Previous:
    """What an existing results file holds.

    Attributes
    ----------
    done : set of str
        Paths with a line (an answer, or an error unless errors are retried).
    answered, failed : int
        Lines with an answer / with an error, among ``done`` (failed: 0 when retried).
    model, method : dict or None, str or None
        Of the first answer line: a resumed run must use the same.
    dropped_partial : bool
        The file ended in a cut-off line, which was removed.
    """

    done: set[str] = field(default_factory=set)
    answered: int = 0
    failed: int = 0
    model: dict | None = None
    method: str | None = None
    dropped_partial: bool = False


def read_previous(out: Path, retry_errors: bool = False) -> Previous:
    """Read ``out`` (if it exists) for a resume, repairing a cut-off last line.

    With ``retry_errors`` the error lines are removed from the file (rewritten through a
    temporary file and an atomic rename), so their images run again and each path keeps
    exactly one line.
    """
    prev = Previous()
    if not out.exists():
        return prev
    raw = out.read_bytes()
    if raw and not raw.endswith(b"\n"):
        cut = raw.rfind(b"\n") + 1
        raw = raw[:cut]
        with open(out, "r+b") as f:
            f.truncate(cut)
        prev.dropped_partial = True
    kept: list[bytes] = []
    for n, line in enumerate(raw.splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            path = d["path"]
        except (ValueError, KeyError, TypeError):
            raise ResultsError(f"{out}:{n} is not a line of digital-eye detect --out; give another --out or --overwrite") from None
        if "error" in d:
            if retry_errors:
                continue
            prev.failed += 1
        else:
            prev.answered += 1
            if prev.model is None:
                prev.model, prev.method = d.get("model"), d.get("method")
        prev.done.add(path)
        kept.append(line)
    if retry_errors and len(kept) != sum(1 for x in raw.splitlines() if x.strip()):
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_bytes(b"".join(x + b"\n" for x in kept))
        os.replace(tmp, out)
    return prev


def check_same_job(prev: Previous, out: Path, model: dict, method: str) -> None:
    """Refuse to append answers of another model or method to ``out``."""
    if prev.model is not None and (prev.model != model or prev.method != method):
        raise ResultsError(
            f"{out} holds answers of model {prev.model.get('name')} {prev.model.get('version')} "
            f"({prev.model.get('detector')}, {prev.method}); this run is {model['name']} "
            f"{model['version']} ({model['detector']}, {method}): give another --out, or --overwrite"
        )


class LineWriter:
    """Appends lines to the results file, flushed at least every ``flush_s`` seconds."""

    def __init__(self, out: Path, overwrite: bool = False, flush_s: float = 1.0) -> None:
        out.parent.mkdir(parents=True, exist_ok=True)
        self._f: IO[str] = open(out, "w" if overwrite else "a", encoding="utf-8")
        self.flush_s = flush_s
        self._last = time.monotonic()
        self.answered = 0
        self.failed = 0

    def write(self, line: dict) -> None:
        self._f.write(json.dumps(line, separators=(",", ":")) + "\n")
        if "error" in line:
            self.failed += 1
        else:
            self.answered += 1
        now = time.monotonic()
        if now - self._last >= self.flush_s:
            self._f.flush()
            self._last = now

    def close(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()

    def __enter__(self) -> "LineWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
