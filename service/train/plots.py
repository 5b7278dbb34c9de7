"""The figure of the eye's policy kernels and their training curves (PNG).

matplotlib is imported on first use, through :func:`service.sim.plots.pyplot` (one clear
message when the optional extra is missing).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..eye.kernel import RadialKernel
from ..plotting import DPI, pyplot

PROFILE_MAX_DISTANCE = 10
"""The radial profiles are drawn out to this distance from the fixation (cells)."""
IMAGE_HALF_WIDTH = 8
"""The 2-D panel shows the trained kernel at offsets ``-8 .. 8`` cells."""
CURVE_SMOOTHING = 5
"""Training curves are drawn as this many epochs' moving mean."""
MAX_LEGEND_CURVES = 8
"""More training curves than this are drawn without a legend."""


def eye_kernel_figure(kernels: Mapping[str, RadialKernel], curves: Mapping[str, Sequence[float]], folder: Path,
                      name: str = "eye_kernel.png") -> Path:
    """The digital eye's policy kernels (radial profiles) and the training curves.

    Parameters
    ----------
    kernels : mapping of str to RadialKernel
        label -> kernel; the first whose label contains "trained" is also drawn in 2-D.
    curves : mapping of str to sequence of float
        label -> mean return per epoch.
    folder : Path
        Where the PNG goes (created if needed).
    name : str
        File name of the PNG.

    Returns
    -------
    Path
        The PNG written.
    """
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=DPI)
    for label, k in kernels.items():
        w = np.asarray(k.weights, float)
        axes[0].plot(k.distances, w / np.abs(w).max(), "o-", ms=2, label=label)
    axes[0].set_xlim(0, PROFILE_MAX_DISTANCE)
    axes[0].set_xlabel("distance from the fixation (cells)")
    axes[0].set_ylabel("kernel weight (scaled to max |w| = 1)")
    axes[0].set_title("radial profile")
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].legend(fontsize=7)
    trained = [k for lab, k in kernels.items() if "trained" in lab]
    if trained:
        img = trained[0].image()
        c, h = img.shape[0] // 2, IMAGE_HALF_WIDTH
        im = axes[1].imshow(img[c - h : c + h + 1, c - h : c + h + 1], cmap="RdBu_r",
                            vmin=-np.abs(img).max(), vmax=np.abs(img).max())
        axes[1].set_title(f"trained kernel, 2-D (offsets -{h}..{h})")
        fig.colorbar(im, ax=axes[1], fraction=0.046)
    for label, ys in curves.items():
        ys = np.asarray(ys, float)
        axes[2].plot(np.convolve(ys, np.ones(CURVE_SMOOTHING) / CURVE_SMOOTHING, mode="valid"), lw=1, label=label)
    axes[2].set_xlabel("epoch (150 simulated searches each)")
    axes[2].set_ylabel(f"return (sum of -entropy, nats; {CURVE_SMOOTHING}-epoch mean)")
    axes[2].set_title("policy gradient on the fitted tables")
    if len(curves) <= MAX_LEGEND_CURVES:
        axes[2].legend(fontsize=6)
    fig.tight_layout()
    path = folder / name
    fig.savefig(path)
    plt.close(fig)
    return path
