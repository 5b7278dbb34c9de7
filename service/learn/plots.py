"""Figures of the evaluation (matplotlib, PNG): Fig. 14 (time vs image size) and Fig. 15
(time vs error as the detector's scaleFactor changes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .benchmark import DECODE_LABEL
from .evaluate import Outcome

LABELS = {"mipomdp": "MI-POMDP (foveated)", "full": "Full image (Viola-Jones)"}


def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(plt, fig, ax, path: Path, xlabel: str, ylabel: str, title: str) -> Path:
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
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for m, colour in (("full", "tab:red"), ("mipomdp", "tab:blue")):
        rows = [o for o in outcomes if o.method == m]
        px = np.array([o.width * o.height for o in rows]) / 1000.0
        ms = np.array([o.ms for o in rows])
        ax.scatter(px, ms, s=4, alpha=0.35, color=colour, label=LABELS[m])
        if len(px) > 1:
            slope = ms.sum() / px.sum()
            xs = np.linspace(0, px.max(), 10)
            ax.plot(xs, slope * xs, color=colour, lw=1.5, label=f"{LABELS[m]}: {slope:.3f} ms/kpx")
    return _finish(plt, fig, ax, folder / name, "image size (thousands of pixels)", "search time (ms)",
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
    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=120)
    for m, colour in (("full", "tab:red"), ("mipomdp", "tab:blue")):
        xs = [p[m]["mean_ms"] for p in points]
        ys = [p[m]["mean_grid_error"] for p in points]
        ax.plot(xs, ys, "o-", color=colour, label=LABELS[m])
        for p, x, y in zip(points, xs, ys):
            ax.annotate(f"{p['scale_factor']:.1f}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    return _finish(plt, fig, ax, folder / name, "mean time per image (ms)", "mean grid error (cells)",
                   "Speed-accuracy trade-off over scaleFactor 1.1 ... 2.0")


def error_by_face_size(report: dict, folder: Path, name: str = "error_by_face_size.png") -> Path:
    """Mean grid error and mean time per face-size bin, both methods."""
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), dpi=120)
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


def backends_figure(rows: list[dict], folder: Path, name: str, title: str) -> Path:
    """Two panels from a ``digital-eye benchmark`` run: the median bytes-to-answer time of
    every contender (and the decode floor), and each contender's hit rate against the
    labelled face's side in pixels.

    Parameters
    ----------
    rows : list of dict
        The per-image rows (:func:`service.learn.benchmark.outcome_rows`).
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
    edges = np.unique(np.quantile(sizes, np.linspace(0, 1, 7)))
    for lab in labels:
        sel = [r for r in rows if r["label"] == lab]
        if not sel or lab == DECODE_LABEL:
            continue
        s = np.array([r["face_size"] for r in sel])
        hit = np.array([r["grid_error"] <= 1.5 for r in sel])
        idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(edges) - 2)
        xs = [np.sqrt(edges[i] * edges[i + 1]) for i in range(len(edges) - 1)]
        ys = [hit[idx == i].mean() if (idx == i).any() else np.nan for i in range(len(edges) - 1)]
        ax2.plot(xs, ys, "o-" if lab.startswith("foveated") else "s--", label=lab)
    ax2.set_xscale("log")
    ax2.set_ylim(0, 1.02)
    fig.suptitle(title)
    folder.mkdir(parents=True, exist_ok=True)
    return _finish(plt, fig, ax2, folder / name, "labelled face side (px, log; sextiles)", "hit rate (grid error <= 1.5 cells)", "")
