"""matplotlib for every figure of the project, imported on the first figure.

matplotlib is an optional extra (``digital-eye[plots]``): the fits, evaluations and
simulations run without it, and a missing install is one clear message, not an import
failure at start-up.
"""

from __future__ import annotations

from typing import Any

PLOTS_EXTRA = "pip install 'digital-eye[plots]'"
"""How to install matplotlib for the figures."""
DPI = 120
"""Resolution of every saved figure."""


def pyplot() -> Any:
    """matplotlib's pyplot on the non-interactive Agg backend (imported on first use).

    Raises
    ------
    ValueError
        matplotlib is not installed (the message says how to install it).
    """
    try:
        import matplotlib
    except ImportError as exc:
        raise ValueError(f"figures need matplotlib, an optional extra: {PLOTS_EXTRA}") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
