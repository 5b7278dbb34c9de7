"""Figures of the evaluation (PNG): Fig. 14 (time vs image size), Fig. 15 (time vs error as
the detector's scaleFactor changes) and the error by face size.

The plotting library is imported on first use (:func:`service.plotting.pyplot`), so the
fitting and evaluation code runs without it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import DPI, pyplot
from .evaluate import Outcome

LABELS = {"mipomdp": "MI-POMDP (foveated)", "full": "Full image (Viola-Jones)"}
"""Legend label of each method."""


def finish(plt, fig, ax, path: Path, xlabel: str, ylabel: str, title: str) -> Path:
    """Label, legend, grid, save as PNG and close one single-axes figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def fig14_time_vs_size(outcomes: list[Outcome], folder: Path, name: str = "fig14_time_vs_size.png") -> Path:
    """Search time against image size in pixels, both methods (cf. the paper's Fig. 14)."""
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=DPI)
    for m, colour in (("full", "tab:red"), ("mipomdp", "tab:blue")):
        rows = [o for o in outcomes if o.method == m]
        px = np.array([o.width * o.height for o in rows]) / 1000.0
        ms = np.array([o.ms for o in rows])
        ax.scatter(px, ms, s=4, alpha=0.35, color=colour, label=LABELS[m])
        if len(px) > 1:
            slope = ms.sum() / px.sum()
            xs = np.linspace(0, px.max(), 10)
            ax.plot(xs, slope * xs, color=colour, lw=1.5, label=f"{LABELS[m]}: {slope:.3f} ms/kpx")
    return finish(plt, fig, ax, folder / name, "image size (thousands of pixels)", "search time (ms)",
                   "Time to find the face vs image size")


def fig15_speed_accuracy(points: list[dict], folder: Path, name: str = "fig15_speed_accuracy.png") -> Path:
    """Mean time vs mean grid error per scaleFactor, both methods (cf. Fig. 15).

    Parameters
    ----------
    points : list of dict
        ``{"scale_factor", "mipomdp": {"mean_ms", "mean_grid_error"}, "full": {...}}``.
    """
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=DPI)
    for m, colour in (("full", "tab:red"), ("mipomdp", "tab:blue")):
        xs = [p[m]["mean_ms"] for p in points]
        ys = [p[m]["mean_grid_error"] for p in points]
        ax.plot(xs, ys, "o-", color=colour, label=LABELS[m])
        for p, x, y in zip(points, xs, ys):
            ax.annotate(f"{p['scale_factor']:.1f}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    return finish(plt, fig, ax, folder / name, "mean time per image (ms)", "mean grid error (cells)",
                   "Speed-accuracy trade-off over scaleFactor 1.1 ... 2.0")


def error_by_face_size(report: dict, folder: Path, name: str = "error_by_face_size.png") -> Path:
    """Mean grid error and mean time per face-size bin, both methods."""
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), dpi=DPI)
    for m, colour, dx in (("full", "tab:red", 0.2), ("mipomdp", "tab:blue", -0.2)):
        rows = report["by_face_size"][m]
        xs = np.arange(len(rows))
        labels = [f"{r['bin'][0]:.0%}-{r['bin'][1]:.0%}" if r["bin"][1] else f">{r['bin'][0]:.0%}" for r in rows]
        axes[0].bar(xs + dx, [r["mean_grid_error"] for r in rows], width=0.4, color=colour, label=LABELS[m])
        axes[1].bar(xs + dx, [r["mean_ms"] for r in rows], width=0.4, color=colour, label=LABELS[m])
        for ax in axes:
            ax.set_xticks(xs, [f"{lab}\n(n={r['n']})" for lab, r in zip(labels, rows)], fontsize=7)
    axes[0].set_ylabel("mean grid error (cells)")
    axes[1].set_ylabel("mean time (ms)")
    axes[0].set_xlabel("face size / image major axis")
    axes[1].set_xlabel("face size / image major axis")
    axes[0].legend(fontsize=8)
    fig.suptitle("Where the foveated search loses: small faces")
    fig.tight_layout()
    path = folder / name
    fig.savefig(path)
    plt.close(fig)
    return path
