"""The benchmark's figure (PNG): bytes-to-answer time and hit rate by face size.

The plotting library is imported on first use (:func:`service.fit.plots.pyplot`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fit.evaluate import HIT_RADIUS
from ..fit.plots import finish
from ..plotting import pyplot
from .benchmark import DECODE_LABEL

SIZE_QUANTILE_BINS = 6
"""The hit-rate panel bins the labelled face sides into this many quantile bins (sextiles)."""


def backends_figure(rows: list[dict], folder: Path, name: str, title: str) -> Path:
    """Two panels from a ``digital-eye benchmark`` run: the median bytes-to-answer time of
    every contender (and the decode floor), and each contender's hit rate against the
    labelled face's side in pixels.

    Parameters
    ----------
    rows : list of dict
        The per-image rows (:func:`service.bench.benchmark.outcome_rows`).
    """
    plt = pyplot()
    labels = list(dict.fromkeys(r["label"] for r in rows))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    med = [float(np.median([r["ms"] for r in rows if r["label"] == lab])) for lab in labels]
    ax1.barh(labels[::-1], med[::-1], color="0.5")
    for y, v in enumerate(med[::-1]):
        ax1.text(v, y, f" {v:.0f} ms" if v >= 10 else f" {v:.1f} ms", va="center", fontsize=8)
    ax1.set_xscale("log")
    ax1.set_xlabel("median time from the JPEG bytes to the answer (ms, log)")
    ax1.grid(alpha=0.3, axis="x")
    sizes = np.array([r["face_size"] for r in rows])
    edges = np.unique(np.quantile(sizes, np.linspace(0, 1, SIZE_QUANTILE_BINS + 1)))
    for lab in labels:
        sel = [r for r in rows if r["label"] == lab]
        if not sel or lab == DECODE_LABEL:
            continue
        s = np.array([r["face_size"] for r in sel])
        hit = np.array([r["grid_error"] <= HIT_RADIUS for r in sel])
        idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(edges) - 2)
        xs = [np.sqrt(edges[i] * edges[i + 1]) for i in range(len(edges) - 1)]
        ys = [hit[idx == i].mean() if (idx == i).any() else np.nan for i in range(len(edges) - 1)]
        ax2.plot(xs, ys, "o-" if lab.startswith("foveated") else "s--", label=lab)
    ax2.set_xscale("log")
    ax2.set_ylim(0, 1.02)
    fig.suptitle(title)
    folder.mkdir(parents=True, exist_ok=True)
    return finish(plt, fig, ax2, folder / name, "labelled face side (px, log; sextiles)", "hit rate (grid error <= 1.5 cells)", "")
