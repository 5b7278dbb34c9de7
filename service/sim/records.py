"""How a Section IV run is recorded: the JSON result file and its provenance.

Every experiment of :mod:`service.sim.experiments` writes one JSON file holding all the
measured numbers, the options and a ``meta`` block (:func:`run_meta`: the command line,
the run time and the Python and numpy versions; the command is recorded by
:func:`service.commandline.command_line`). Arrays are written as lists.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Any

import numpy as np


def run_meta(command: str | None, seconds: float, **extra: Any) -> dict[str, Any]:
    """The ``meta`` block of a result: command, wall time (0.1 s), Python and numpy versions."""
    return {
        "command": command,
        "seconds": round(seconds, 1),
        "python": platform.python_version(),
        "numpy": np.__version__,
        **extra,
    }


def jsonable(x: Any) -> Any:
    """``json.dumps`` fallback: numpy arrays become lists, numpy scalars Python numbers."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` to ``path`` (indented, a trailing newline), creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=False, default=jsonable) + "\n")
