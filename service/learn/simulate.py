"""Section IV experiments on the I-POMDP: Table I, Figs. 6-9 and the 11 x 11 comparison.

Each experiment function takes a frozen options dataclass and an output JSON path (and a
figure directory), runs niced-friendly single-process numpy code with tqdm progress, and
writes the JSON (all numbers measured, plus the options, FPOC parameters and run time) and
matplotlib PNGs. Nothing is hard-coded: every number comes from a seeded run.

Scoring (Section IV-D): after ``t`` fixations a trial is correct when the belief's argmax
is the target ("% correct on the N-AFC task"); before any fixation the belief is uniform
and the score is chance, ``1/N``. "Fixations to reach 90 %" interpolates the % correct
curve linearly between consecutive fixation counts (:func:`fixations_to_reach`).
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm.auto import tqdm

from service.eye.kernel import RadialKernel

from .fpoc import FPOC, fpoc_params, make_fpoc
from .ipomdp import GaussianIPOMDP, SearchEnv
from .policies_sim import (
    CentrePolicy,
    ConvolutionalPolicy,
    FixateTargetGreedy,
    LogisticPolicy,
    PercentCorrectGreedy,
    RandomPolicy,
)
from .policy_gradient import TrainOptions, TrainResult, train
from .plots import pyplot

PAPER_TABLE1 = {
    "learned-infomax": 7.86,
    "percent-correct-greedy": 8.96,
    "fixate-target": 9.25,
    "random": 11.33,
}
"""Table I of the paper (fixations to 90 % correct, 49-AFC) -- for comparison only."""
PAPER_COMPARE11 = {"learned-infomax": 18.0, "learned-fixate-target": 20.0}
"""Section IV-F (121-AFC) -- for comparison only."""


# --------------------------------------------------------------------------- evaluation


def fixations_to_reach(curve: np.ndarray, level: float = 0.9) -> float | None:
    """Fixations at which ``curve`` first reaches ``level``, linearly interpolated.

    Parameters
    ----------
    curve : (T + 1,) float
        % correct (as a fraction) after 0, 1, ..., T fixations.
    level : float

    Returns
    -------
    float or None
        ``t - 1 + (level - c[t-1]) / (c[t] - c[t-1])`` for the first ``t`` with
        ``c[t] >= level``; ``None`` if the curve never gets there.
    """
    c = np.asarray(curve, float)
    hit = np.flatnonzero(c >= level)
    if hit.size == 0:
        return None
    t = int(hit[0])
    if t == 0:
        return 0.0
    return float(t - 1 + (level - c[t - 1]) / (c[t] - c[t - 1]))


@dataclass(frozen=True)
class EvalResult:
    """% correct after 0..T fixations for one policy.

    Attributes
    ----------
    curve : (T + 1,) float64
    fixations_to_90 : float | None
    trials : int
    seconds : float
    """

    curve: np.ndarray
    fixations_to_90: float | None
    trials: int
    seconds: float


def evaluate(
    env: SearchEnv,
    policy,
    repeats: int,
    fixations: int,
    rng: np.random.Generator,
    batch: int = 4900,
    progress: bool = True,
) -> EvalResult:
    """Run every location as the target ``repeats`` times for ``fixations`` fixations.

    Parameters
    ----------
    env : SearchEnv
    policy : Policy
    repeats : int
        Trials per target location (100 in the paper: 4,900 on 7 x 7, 12,100 on 11 x 11).
    fixations : int
        Fixations per trial, T.
    rng : numpy.random.Generator
    batch : int
        Trials simulated at once.

    Returns
    -------
    EvalResult
    """
    t0 = time.perf_counter()
    targets = np.repeat(np.arange(env.N), repeats)
    hits = np.zeros(fixations + 1)
    hits[0] = len(targets) / env.N
    bar = tqdm(total=len(targets) * fixations, desc=getattr(policy, "name", "eval"),
               disable=not progress, leave=False)
    for lo in range(0, len(targets), batch):
        tg = targets[lo : lo + batch]
        b = env.reset(len(tg), rng, tg)
        for t in range(1, fixations + 1):
            b, _ = env.step(policy.act(b, rng), rng)
            hits[t] += np.count_nonzero(b.argmax(axis=1) == tg)
            bar.update(len(tg))
    bar.close()
    curve = hits / len(targets)
    return EvalResult(curve, fixations_to_reach(curve), len(targets), time.perf_counter() - t0)


# --------------------------------------------------------------------------- training


def train_conv(
    n: int,
    fpoc: FPOC,
    options: TrainOptions,
    seed: int,
    progress: bool = True,
    full: bool = False,
) -> TrainResult:
    """Train a convolutional (or, with ``full``, full-theta) logistic policy from zeros."""
    env = GaussianIPOMDP(n, fpoc)
    provenance = {
        "kind": "policy-gradient",
        "n": n,
        "fpoc": fpoc_params(fpoc),
        "train": asdict(options),
        "seed": seed,
    }
    policy = LogisticPolicy.zeros(n) if full else ConvolutionalPolicy.zeros(n, provenance)
    return train(env, policy, options, np.random.default_rng(seed), progress,
                 desc=f"train {n}x{n} {fpoc.name} {options.reward} seed {seed}")


def _meta(command: str | None, seconds: float, **extra) -> dict:
    return {
        "command": command,
        "seconds": round(seconds, 1),
        "python": platform.python_version(),
        "numpy": np.__version__,
        **extra,
    }


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=False, default=_jsonable) + "\n")


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")




# --------------------------------------------------------------------------- Table I


@dataclass(frozen=True)
class Table1Options:
    """Options of :func:`table1` (Table I and Figs. 7a/7b, 7 x 7, human FPOC).

    Parameters
    ----------
    n : int
        Grid side (7).
    seed : int
    repeats : int
        Trials per target location (100 -> 4,900 trials per policy).
    fixations : int
        Fixations per evaluation trial.
    mc_samples : int
        Monte Carlo draws per step of the %-correct greedy policy.
    train : TrainOptions
        Policy-gradient options for the learned infomax kernel.
    """

    n: int = 7
    seed: int = 0
    repeats: int = 100
    fixations: int = 30
    mc_samples: int = 64
    train: TrainOptions = field(default_factory=lambda: TrainOptions(epochs=1500))


def table1(opts: Table1Options, out: Path, figures: Path | None, command: str | None = None,
           progress: bool = True) -> dict:
    """Table I and Fig. 7: learn the infomax kernel, evaluate the five policies.

    Writes ``out`` (JSON; key ``fixations_to_90``: policy -> fixations to 90 %), the
    learned kernel next to it (``<out stem>_kernel.npz``) and, with ``figures``,
    ``sim_fig7a_percent_correct.png`` and ``sim_fig7b_kernel_7x7.png``.
    """
    t0 = time.perf_counter()
    fpoc = make_fpoc("human")
    res = train_conv(opts.n, fpoc, opts.train, opts.seed, progress)
    kernel: RadialKernel = res.policy.kernel  # type: ignore[attr-defined]
    env = GaussianIPOMDP(opts.n, fpoc)
    policies = {
        "learned-infomax": res.policy,
        "percent-correct-greedy": PercentCorrectGreedy(env.D, n_samples=opts.mc_samples),
        "fixate-target": FixateTargetGreedy(),
        "random": RandomPolicy(env.N),
        "centre": CentrePolicy(opts.n),
    }
    evals: dict[str, EvalResult] = {}
    for i, (name, pol) in enumerate(policies.items()):
        rng = np.random.default_rng([opts.seed, 1000 + i])
        evals[name] = evaluate(env, pol, opts.repeats, opts.fixations, rng, progress=progress)
    kpath = out.with_name(out.stem + "_kernel.npz")
    kernel = RadialKernel(kernel.n, kernel.weights, {**kernel.provenance, "command": command})
    out.parent.mkdir(parents=True, exist_ok=True)
    kernel.save(kpath)
    data = {
        "experiment": "table1",
        "fixations_to_90": {k: v.fixations_to_90 for k, v in evals.items()},
        "paper_fixations_to_90": PAPER_TABLE1,
        "percent_correct": {k: v.curve for k, v in evals.items()},
        "eval_seconds": {k: round(v.seconds, 1) for k, v in evals.items()},
        "trials_per_policy": evals["random"].trials,
        "train_seconds": round(res.seconds, 1),
        "train_returns_last100": float(res.returns[-100:].mean()),
        "kernel": {"distances": kernel.distances, "weights": kernel.weights, "file": kpath.name},
        "fpoc": fpoc_params(fpoc),
        "options": asdict(opts),
        "meta": _meta(command, time.perf_counter() - t0),
    }
    _write_json(out, data)
    if figures is not None:
        figures.mkdir(parents=True, exist_ok=True)
        plot_percent_correct(
            {k: v.curve for k, v in evals.items()},
            figures / "sim_fig7a_percent_correct.png",
            f"% correct, {opts.n}x{opts.n} ({opts.n**2}-AFC), human FPOC, {evals['random'].trials} trials each",
        )
        plot_kernels({"infomax, human FPOC": [kernel]}, figures / f"sim_fig7b_kernel_{opts.n}x{opts.n}.png",
                     fpocs=None)
    return data


# --------------------------------------------------------------------------- Fig. 6


@dataclass(frozen=True)
class LearningCurveOptions:
    """Options of :func:`learning_curves` (Fig. 6: full theta vs weight sharing).

    Parameters
    ----------
    n : int
        Grid side (the paper's Fig. 6 is 11 x 11: 14,641 vs 61 parameters).
    seed : int
    full_epochs, tied_epochs : int
        Epochs of each run.
    train : TrainOptions
        Shared options (``epochs`` is overridden by the two above).
    smooth : int
        Moving-average window (epochs) for the curves and the speed-up measurement.
    """

    n: int = 11
    seed: int = 0
    full_epochs: int = 5000
    tied_epochs: int = 500
    train: TrainOptions = field(default_factory=TrainOptions)
    smooth: int = 25


def _smooth(x: np.ndarray, w: int) -> np.ndarray:
    w = max(1, min(w, len(x)))
    c = np.cumsum(np.concatenate([[0.0], x]))
    out = (c[w:] - c[:-w]) / w
    return np.concatenate([np.full(w - 1, np.nan), out])


def epochs_to_fraction(returns: np.ndarray, start: float, goal: float, frac: float, w: int) -> int | None:
    """First epoch whose ``w``-epoch moving average covers ``frac`` of ``start -> goal``."""
    s = _smooth(returns, w)
    thr = start + frac * (goal - start)
    hit = np.flatnonzero(s >= thr)
    return int(hit[0]) if hit.size else None


def learning_curves(opts: LearningCurveOptions, out: Path, figures: Path | None,
                    command: str | None = None, progress: bool = True) -> dict:
    """Fig. 6: learning curves with a full N x N theta and with weight sharing."""
    t0 = time.perf_counter()
    fpoc = make_fpoc("human")
    tied = train_conv(opts.n, fpoc, replace(opts.train, epochs=opts.tied_epochs), opts.seed, progress)
    full = train_conv(opts.n, fpoc, replace(opts.train, epochs=opts.full_epochs), opts.seed, progress, full=True)
    # both runs start from theta = 0 (the random policy); the full-theta run moves slowly, so
    # its first epochs give the starting return
    start = float(np.mean(full.returns[: opts.smooth]))
    goal = float(np.mean(tied.returns[-opts.smooth * 4:]))
    speed = {}
    for frac in (0.5, 0.8, 0.9):
        et = epochs_to_fraction(tied.returns, start, goal, frac, opts.smooth)
        ef = epochs_to_fraction(full.returns, start, goal, frac, opts.smooth)
        speed[f"{int(frac * 100)}%"] = {
            "tied_epochs": et,
            "full_epochs": ef,
            "ratio": (ef / et) if (et and ef) else None,
        }
    data = {
        "experiment": "learning-curves",
        "n": opts.n,
        "params": {"full": opts.n**4, "tied": int(tied.policy.params.size)},  # type: ignore[attr-defined]
        "returns": {"full": full.returns, "tied": tied.returns},
        "train_seconds": {"full": round(full.seconds, 1), "tied": round(tied.seconds, 1)},
        "speedup": speed,
        "speedup_reference": {"start": start, "goal_tied_final": goal, "smooth": opts.smooth},
        "paper": "weight sharing learns about 20x faster",
        "options": asdict(opts),
        "meta": _meta(command, time.perf_counter() - t0),
    }
    _write_json(out, data)
    if figures is not None:
        plt = pyplot()
        figures.mkdir(parents=True, exist_ok=True)
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        ax = axes[0]
        ax.plot(_smooth(full.returns, opts.smooth), color="tab:blue")
        ax.set_title(f"full theta ({opts.n**4} parameters)")
        ax = axes[1]
        ax.plot(_smooth(full.returns, opts.smooth)[: opts.tied_epochs], color="tab:blue", label="full theta")
        ax.plot(_smooth(tied.returns, opts.smooth), color="tab:red",
                label=f"weight sharing ({tied.policy.params.size} parameters)")  # type: ignore[attr-defined]
        ax.set_title("with weight sharing")
        ax.legend(loc="lower right")
        for ax in axes:
            ax.set_xlabel("epoch (150 episodes)")
            ax.set_ylabel(f"mean return (sum of b log b), {opts.smooth}-epoch avg")
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(figures / "sim_fig6_learning_curves.png", dpi=120)
        plt.close(fig)
    return data


# --------------------------------------------------------------------------- Figs. 7b, 8a, 9


@dataclass(frozen=True)
class KernelOptions:
    """Options of :func:`kernels` (Figs. 7b, 8a, 9: learned kernels, mean of ``seeds``).

    Parameters
    ----------
    conditions : tuple of str
        ``"<n>:<fpoc>:<reward>"`` items, e.g. ``"11:human:infomax"``.
    seeds : int
        Learned policies averaged per condition (10 in the paper's Fig. 9).
    seed : int
        Base seed; run ``i`` of a condition uses ``seed + i``.
    train : TrainOptions
    """

    conditions: tuple[str, ...] = (
        "11:human:infomax",
        "11:exponential:infomax",
        "11:camera:infomax",
    )
    seeds: int = 10
    seed: int = 0
    train: TrainOptions = field(default_factory=lambda: TrainOptions(epochs=400, lr=0.1, anneal=200.0))


def _cond_name(c: str) -> str:
    n, f, r = c.split(":")
    return f"{n}x{n}_{f}_{r}"


def kernels(opts: KernelOptions, out: Path, figures: Path | None, command: str | None = None,
            progress: bool = True) -> dict:
    """Learn ``seeds`` kernels per condition; write their mean (and each) to JSON + figures."""
    t0 = time.perf_counter()
    results: dict[str, dict] = {}
    learned: dict[str, list[RadialKernel]] = {}
    fpocs: dict[str, FPOC] = {}
    for cond in opts.conditions:
        n_s, fname, reward = cond.split(":")
        n = int(n_s)
        fpoc = make_fpoc(fname)
        topt = replace(opts.train, reward=reward)
        ks, secs, rets = [], [], []
        for i in range(opts.seeds):
            r = train_conv(n, fpoc, topt, opts.seed + i, progress)
            ks.append(r.policy.kernel)  # type: ignore[attr-defined]
            secs.append(r.seconds)
            rets.append(float(r.returns[-50:].mean()))
        W = np.stack([k.weights for k in ks])
        mean = RadialKernel(n, W.mean(axis=0), {
            "kind": "policy-gradient-mean", "n": n, "fpoc": fpoc_params(fpoc),
            "train": asdict(topt), "seeds": [opts.seed + i for i in range(opts.seeds)],
            "command": command,
        })
        name = _cond_name(cond)
        kpath = out.with_name(f"{out.stem}_{name}.npz")
        out.parent.mkdir(parents=True, exist_ok=True)
        mean.save(kpath)
        d = mean.distances
        results[name] = {
            "n": n, "fpoc": fpoc_params(fpoc), "reward": reward,
            "distances": d, "mean_weights": mean.weights, "sd_weights": W.std(axis=0),
            "argmax_distance": float(d[np.argmax(mean.weights)]),
            "weights_per_seed": W, "final_returns": rets,
            "train_seconds_per_seed": [round(s, 1) for s in secs],
            "file": kpath.name,
        }
        learned[name] = ks
        fpocs[name] = fpoc
    data = {
        "experiment": "kernels",
        "kernels": results,
        "options": asdict(opts),
        "meta": _meta(command, time.perf_counter() - t0),
    }
    _write_json(out, data)
    if figures is not None:
        figures.mkdir(parents=True, exist_ok=True)
        for name, ks in learned.items():
            plot_kernels({name: ks}, figures / f"sim_kernel_{name}.png", fpocs={name: fpocs[name]})
        fig9 = [k for k in learned if k.startswith("11x11_") and k.endswith("_infomax")]
        if fig9:
            plot_kernels({k: learned[k] for k in fig9}, figures / "sim_fig9_fpoc_kernels.png",
                         fpocs={k: fpocs[k] for k in fig9})
    return data


# --------------------------------------------------------------------------- 11 x 11


@dataclass(frozen=True)
class Compare11Options:
    """Options of :func:`compare11` (Section IV-F, Fig. 8b: 121-AFC).

    Parameters
    ----------
    n : int
    seed : int
    repeats : int
        Trials per location (100 -> 12,100 per controller).
    fixations : int
    train : TrainOptions
        ``reward`` is overridden per controller.
    """

    n: int = 11
    seed: int = 0
    repeats: int = 100
    fixations: int = 45
    train: TrainOptions = field(default_factory=lambda: TrainOptions(epochs=800, lr=0.1, anneal=400.0))


def compare11(opts: Compare11Options, out: Path, figures: Path | None, command: str | None = None,
              progress: bool = True) -> dict:
    """Train infomax and fixate-target controllers on 11 x 11; fixations to 90 % (121-AFC)."""
    t0 = time.perf_counter()
    fpoc = make_fpoc("human")
    env = GaussianIPOMDP(opts.n, fpoc)
    evals, secs, ks = {}, {}, {}
    for i, reward in enumerate(("infomax", "fixate-target")):
        r = train_conv(opts.n, fpoc, replace(opts.train, reward=reward), opts.seed, progress)
        name = f"learned-{reward}"
        secs[name] = round(r.seconds, 1)
        k = r.policy.kernel  # type: ignore[attr-defined]
        ks[name] = RadialKernel(k.n, k.weights, {**k.provenance, "command": command})
        out.parent.mkdir(parents=True, exist_ok=True)
        ks[name].save(out.with_name(f"{out.stem}_{name}.npz"))
        evals[name] = evaluate(env, r.policy, opts.repeats, opts.fixations,
                               np.random.default_rng([opts.seed, 2000 + i]), progress=progress)
    for i, (name, pol) in enumerate((("fixate-target-greedy", FixateTargetGreedy()),
                                     ("random", RandomPolicy(env.N)))):
        evals[name] = evaluate(env, pol, opts.repeats, opts.fixations,
                               np.random.default_rng([opts.seed, 3000 + i]), progress=progress)
    data = {
        "experiment": "compare11",
        "fixations_to_90": {k: v.fixations_to_90 for k, v in evals.items()},
        "paper_fixations_to_90": PAPER_COMPARE11,
        "percent_correct": {k: v.curve for k, v in evals.items()},
        "trials_per_policy": evals["random"].trials,
        "train_seconds": secs,
        "kernels": {k: {"distances": v.distances, "weights": v.weights,
                        "argmax_distance": float(v.distances[np.argmax(v.weights)]),
                        "file": f"{out.stem}_{k}.npz"} for k, v in ks.items()},
        "fpoc": fpoc_params(fpoc),
        "options": asdict(opts),
        "meta": _meta(command, time.perf_counter() - t0),
    }
    _write_json(out, data)
    if figures is not None:
        figures.mkdir(parents=True, exist_ok=True)
        plot_percent_correct({k: v.curve for k, v in evals.items()}, figures / "sim_fig8b_percent_correct_11x11.png",
                             f"% correct, {opts.n}x{opts.n} ({opts.n**2}-AFC), human FPOC")
        plot_kernels({k: [v] for k, v in ks.items()}, figures / f"sim_fig8a_kernels_{opts.n}x{opts.n}.png",
                     fpocs=None)
    return data


# --------------------------------------------------------------------------- plots


def plot_percent_correct(curves: dict[str, np.ndarray], path: Path, title: str) -> None:
    """% correct vs fixations (Figs. 7a, 8b), with the 90 % line."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name, c in curves.items():
        ax.plot(np.arange(len(c)), 100 * np.asarray(c), marker=".", label=name)
    ax.axhline(90, color="k", lw=0.8, ls="--")
    ax.set_xlabel("fixations")
    ax.set_ylabel("% correct")
    ax.set_ylim(0, 101)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_kernels(groups: dict[str, Sequence[RadialKernel]], path: Path,
                 fpocs: dict[str, FPOC] | None) -> None:
    """One column per group: (FPOC,) the 1-D profile (mean +- sd over kernels) and the
    2-D filter of the mean kernel (Figs. 7b, 8a, 9)."""
    plt = pyplot()
    names = list(groups)
    rows = 3 if fpocs else 2
    fig, axes = plt.subplots(rows, len(names), figsize=(4.2 * len(names), 3.3 * rows), squeeze=False)
    for j, name in enumerate(names):
        ks = groups[name]
        W = np.stack([k.weights for k in ks])
        mean = RadialKernel(ks[0].n, W.mean(axis=0))
        d = mean.distances
        r = 0
        if fpocs:
            ax = axes[0, j]
            e = np.linspace(0, d.max(), 200)
            ax.plot(e, fpocs[name](e), color="k")
            ax.set_xlabel("eccentricity (cells)")
            ax.set_ylabel("d'")
            ax.set_title(f"FPOC: {fpocs[name].name}", fontsize=9)
            ax.grid(alpha=0.3)
            r = 1
        ax = axes[r, j]
        ax.errorbar(d, mean.weights, yerr=W.std(axis=0) if len(ks) > 1 else None, marker="o", ms=3, capsize=2)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel("distance from fixation (cells)")
        ax.set_ylabel("kernel weight")
        ax.set_title(f"{name} (mean of {len(ks)})", fontsize=9)
        ax.grid(alpha=0.3)
        ax = axes[r + 1, j]
        img = mean.image()
        m = np.abs(img).max() or 1.0
        im = ax.imshow(img, cmap="RdBu_r", vmin=-m, vmax=m)
        c = mean.n - 1
        ax.set_xticks([0, c, 2 * c], [-c, 0, c])
        ax.set_yticks([0, c, 2 * c], [-c, 0, c])
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
