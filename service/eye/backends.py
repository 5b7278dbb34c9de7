"""The detector backends the project ships, by name: the one list the service, the CLI
and model files consult (a new backend is one :class:`~service.eye.detectors.DetectorSpec`
subclass added here)."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

from .cnn import CnnSpec
from .detectors import DetectorSpec
from .haar import HaarSpec

BACKENDS: Mapping[str, type[DetectorSpec]] = MappingProxyType({"haar": HaarSpec, "cnn": CnnSpec})
"""``name -> spec class`` of every shipped backend, the default first."""
DETECTOR_NAMES = tuple(BACKENDS)
"""The backends' names: ``haar`` (OpenCV's cascade, always installed) and ``cnn``
(libfacedetection's CNN, the optional extra ``pip install 'digital-eye[cnn]'``)."""


def spec_from_dict(d: Mapping[str, Any], backends: Mapping[str, type[DetectorSpec]] = BACKENDS) -> DetectorSpec:
    """The spec a ``model.json`` ``detector`` block describes.

    Parameters
    ----------
    d : dict
        With ``name`` and the backend's parameters.
    backends : dict
        Where to look the name up (tests add their own backends).

    Raises
    ------
    ValueError
        For an unknown backend name or parameter.
    """
    name = d.get("name", "")
    if name not in backends:
        raise ValueError(f"unknown detector {name!r}; known: {sorted(backends)}")
    return backends[name].from_dict(dict(d))


def backend_named(name: str, backends: Mapping[str, type[DetectorSpec]] = BACKENDS) -> type[DetectorSpec]:
    """The spec class of backend ``name``; ``ValueError`` for an unknown one."""
    if name not in backends:
        raise ValueError(f"unknown detector {name!r}; known: {sorted(backends)}")
    return backends[name]
