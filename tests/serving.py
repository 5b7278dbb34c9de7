"""Helpers shared by the tests that start a real server process."""

from __future__ import annotations

import socket
from pathlib import Path


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def model_dir(tmp: Path) -> Path:
    """The embedded default model when the repo has one, else an untrained one in ``tmp``."""
    from service.eye.model import default_model_dir, untrained_model

    default = default_model_dir()
    if (default / "model.json").is_file():
        return default
    untrained_model().save(tmp / "untrained")
    return tmp / "untrained"
