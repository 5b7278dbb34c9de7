"""Train the eye's kernel on recorded looks and compare kernels on held-out recordings (issue 10, item 3).

``train``: for each candidate recipe, policy gradient (eqs. 23-26, infomax reward) on the
replayed eye (:class:`service.train.replay.ReplayEyeEnv`) of an inner-training part of the
training recording, a snapshot every ``--every`` epochs scored on the inner-validation
part (the rest of the training images, never a held-out one) as it would be deployed;
the best (recipe, epochs) is then trained again on all training images and saved::

    OMP_NUM_THREADS=1 nice -n 19 python scripts/policy_replay.py train --model models/genki-haar/folds/fold-0 \
        --recording ../cache/replay/fold0-train.npz --out ../cache/replay/kernel-replay.npz \
        --json ../cache/replay/train.json

``compare``: the deployed search replayed on held-out recordings with each kernel -- the
toolbox heuristic (the shipped default), the kernel trained on drawn counts
(``kernel-trained.npz`` of the fold) and the replay-trained one -- the same recorded looks
for all, so the comparison is exact and paired::

    OMP_NUM_THREADS=1 nice -n 19 python scripts/policy_replay.py compare --model models/genki-haar/folds/fold-0 \
        --recording ../cache/replay/fold0-heldout.npz --kernel replay=../cache/replay/kernel-replay.npz \
        --json docs/results/policy_replay_compare.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.commandline import command_line  # noqa: E402
from service.eye.kernel import RadialKernel  # noqa: E402
from service.eye.model import EyeModel  # noqa: E402
from service.fit.folds import held_out_names  # noqa: E402
from service.eye.results import SearchOptions  # noqa: E402
from service.train.recorder import Recording  # noqa: E402
from service.train.replay import ReplayTrainOptions, train_replay_kernel  # noqa: E402
from service.train.replay_search import evaluate_replay  # noqa: E402

SAMPLE_SEEDS = (0, 1, 2, 3, 4)
"""Seeds of a sampled deployment (each image searched once per seed)."""
RECIPES = {
    # the deployed heuristic's gain and support, its first fixation as deployed: argmax deployment
    # (weights kept > 0, so the deployed first fixation stays the centre)
    "local-g300-lr2": dict(init_gain=300.0, radius=float(np.sqrt(8.0)), positive=True, deployed_start=True, lr=2.0),
    "local-g300-lr10": dict(init_gain=300.0, radius=float(np.sqrt(8.0)), positive=True, deployed_start=True, lr=10.0),
    # the same, every weight trainable (the far field can move the deployed first fixation)
    "all-g300-lr2": dict(init_gain=300.0, radius=None, deployed_start=True, lr=2.0),
    # the drawn-counts recipe (gain 30, sampled from the first fixation) on real looks: sampled deployment
    "all-g30-sampled": dict(init_gain=30.0, radius=None, deployed_start=False, lr=0.02),
}
"""Candidate recipes; each is deployed the way it was trained (see ``deployment``)."""


def deployment(recipe: dict) -> SearchOptions:
    """Argmax (the shipped search) for recipes trained with the deployed start, else sampling."""
    return SearchOptions(sample=not recipe["deployed_start"], trace=False)


def seeds_for(options: SearchOptions) -> tuple[int, ...]:
    return SAMPLE_SEEDS if options.sample else (0,)


def load_recordings(paths: list[str]) -> Recording:
    return Recording.concatenate([Recording.load(p) for p in paths])


def summary(ev: dict) -> dict:
    return {k: v for k, v in ev.items() if k not in ("errors", "fixations")}


def _script_command(name: str) -> str:
    return command_line(program=f"OMP_NUM_THREADS=1 python scripts/{name}")


def cmd_train(args: argparse.Namespace) -> int:
    model = EyeModel.load(args.model)
    rec = load_recordings(args.recording)
    if rec.model_version != model.version:
        raise SystemExit(f"recording made with model {rec.model_version}, not {model.version}")
    if set(rec.names) & held_out_names(model):
        raise SystemExit("the training recording holds images the fold model held out")
    if args.fixed:
        name, _, epochs = args.fixed.partition(":")
        report = {"command": _script_command("policy_replay.py"), "model": args.model, "images": rec.n_images,
                  "fixed": {"recipe": name, "epochs": int(epochs)}, "seed": args.seed}
        return _final(args, model, rec, name, int(epochs), report, "given (--fixed), not chosen")
    order = np.random.default_rng(args.seed).permutation(rec.n_images)
    val, inner = rec.subset(np.sort(order[: args.val])), rec.subset(np.sort(order[args.val:]))
    recipes = {k: v for k, v in RECIPES.items() if not args.recipes or k in args.recipes}
    report: dict = {"command": _script_command("policy_replay.py"), "model": args.model,
                    "images": rec.n_images, "inner_train": inner.n_images, "validation": val.n_images,
                    "epochs": args.epochs, "every": args.every, "episodes": args.episodes, "recipes": {}}
    best: tuple[float, float, str, int] | None = None
    for name, recipe in recipes.items():
        opts = ReplayTrainOptions(epochs=args.epochs, episodes=args.episodes, **recipe)
        t0 = time.perf_counter()
        _, result, history = train_replay_kernel(model.observation, inner, opts, np.random.default_rng(args.seed),
                                                 snapshots=args.every)
        dep = deployment(recipe)
        rows = []
        for i, k in enumerate(history):
            ev = summary(evaluate_replay(val, model.observation, k, dep, seeds_for(dep), model.no_face_prior))
            rows.append({"epochs": i * args.every, **ev})
            key = (round(ev["mean_grid_error"], 6), ev["mean_fixations"], name, i * args.every)
            if i > 0 and (best is None or key < best):
                best = key
        report["recipes"][name] = {"options": dataclasses.asdict(opts), "sample": dep.sample,
                                   "returns_first10": float(result.returns[:10].mean()),
                                   "returns_last10": float(result.returns[-10:].mean()),
                                   "seconds": round(time.perf_counter() - t0, 1), "validation": rows}
        print(name, json.dumps([(r["epochs"], round(r["mean_grid_error"], 3), round(r["hit_rate"], 3),
                                 round(r["mean_fixations"], 2), r["first_fixation"]) for r in rows]))
    assert best is not None
    _, _, name, epochs = best
    report["chosen"] = {"recipe": name, "epochs": epochs}
    return _final(args, model, rec, name, epochs, report, f"{val.n_images} validation images of the training recording")


def _final(args: argparse.Namespace, model: EyeModel, rec: Recording, name: str, epochs: int, report: dict,
           chosen_on: str) -> int:
    """Train recipe ``name`` for ``epochs`` on the whole training recording and save it."""
    opts = ReplayTrainOptions(epochs=epochs, episodes=args.episodes, **RECIPES[name])
    kernel, result, _ = train_replay_kernel(model.observation, rec, opts, np.random.default_rng(args.seed))
    prov = {**kernel.provenance, "command": report["command"], "tables": args.model, "tables_version": model.version,
            "seed": args.seed, "chosen_on": chosen_on,
            "deployed_sample": deployment(RECIPES[name]).sample}
    kernel = RadialKernel(kernel.n, kernel.weights, prov)
    kernel.save(args.out)
    report["final"] = {"returns_first10": float(result.returns[:10].mean()),
                       "returns_last10": float(result.returns[-10:].mean()), "seconds": round(result.seconds, 1),
                       "weights": [round(float(w), 4) for w in kernel.weights]}
    print(f"chosen {name} at {epochs} epochs -> {args.out}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0


def cmd_select_seed(args: argparse.Namespace) -> int:
    """Train one recipe with several seeds on the inner-training images, keep the seed
    with the lowest validation error (the kernel as trained on the inner part, no retraining)."""
    model = EyeModel.load(args.model)
    rec = load_recordings(args.recording)
    if rec.model_version != model.version or set(rec.names) & held_out_names(model):
        raise SystemExit("the recording must be of the fold model's training images")
    order = np.random.default_rng(args.split_seed).permutation(rec.n_images)
    val, inner = rec.subset(np.sort(order[: args.val])), rec.subset(np.sort(order[args.val:]))
    recipe = RECIPES[args.recipe]
    dep = deployment(recipe)
    opts = ReplayTrainOptions(epochs=args.epochs, episodes=args.episodes, **recipe)
    report: dict = {"command": _script_command("policy_replay.py"), "model": args.model, "images": rec.n_images,
                    "inner_train": inner.n_images, "validation": val.n_images, "recipe": args.recipe,
                    "options": dataclasses.asdict(opts), "seeds": {}}
    best = None
    for seed in args.seeds:
        kernel, result, _ = train_replay_kernel(model.observation, inner, opts, np.random.default_rng(seed))
        ev = summary(evaluate_replay(val, model.observation, kernel, dep, seeds_for(dep), model.no_face_prior))
        report["seeds"][str(seed)] = {**ev, "returns_last10": float(result.returns[-10:].mean())}
        print(f"seed {seed}: validation error {ev['mean_grid_error']:.3f} hit {ev['hit_rate']:.3f} "
              f"fixations {ev['mean_fixations']:.2f} first {ev['first_fixation']}")
        key = (round(ev["mean_grid_error"], 6), ev["mean_fixations"], seed)
        if best is None or key < best[0]:
            best = (key, seed, kernel)
    assert best is not None
    _, seed, kernel = best
    prov = {**kernel.provenance, "command": report["command"], "tables": args.model, "tables_version": model.version,
            "seed": seed, "chosen_on": f"validation error on {val.n_images} training images, among seeds {args.seeds}",
            "deployed_sample": dep.sample}
    RadialKernel(kernel.n, kernel.weights, prov).save(args.out)
    report["chosen_seed"] = seed
    print(f"chosen seed {seed} -> {args.out}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0


def paired(a: np.ndarray, b: np.ndarray) -> dict:
    """Mean of ``a - b`` over images (each averaged over seeds) and its standard error."""
    d = np.asarray(a).mean(axis=0) - np.asarray(b).mean(axis=0)
    return {"mean": float(d.mean()), "se": float(d.std(ddof=1) / np.sqrt(d.size))}


def cmd_compare(args: argparse.Namespace) -> int:
    model = EyeModel.load(args.model)
    rec = load_recordings(args.recording)
    if rec.model_version != model.version:
        raise SystemExit(f"recording made with model {rec.model_version}, not {model.version}")
    held = held_out_names(model)
    if not set(rec.names) <= held and not args.training_images:
        raise SystemExit("the comparison recording holds images the fold model was fitted on (--training-images)")
    n = model.grid_size
    kernels = {"toolbox": RadialKernel.toolbox_heuristic(n)}
    drawn = Path(args.model) / "kernel-trained.npz"
    if drawn.is_file():
        kernels["drawn-counts"] = RadialKernel.load(drawn)
    for spec in args.kernel:
        name, _, path = spec.partition("=")
        kernels[name] = RadialKernel.load(path)
    out: dict = {"command": _script_command("policy_replay.py"), "model": args.model, "images": rec.n_images,
                 "policies": {}}
    raw = {}
    for name, k in kernels.items():
        for sample in (False, True):
            opts = SearchOptions(sample=sample, trace=False)
            ev = evaluate_replay(rec, model.observation, k, opts, seeds_for(opts), model.no_face_prior)
            key = f"{name} ({'sampled' if sample else 'argmax'})"
            raw[key] = ev
            out["policies"][key] = {**summary(ev), "provenance_kind": k.provenance.get("kind")}
            print(f"{key:32s} error {ev['mean_grid_error']:.3f} hit {ev['hit_rate']:.3f} "
                  f"fixations {ev['mean_fixations']:.2f} first {ev['first_fixation']}")
    for cap in args.cap:
        opts = SearchOptions(max_fixations=cap, trace=False)
        ev = evaluate_replay(rec, model.observation, kernels["toolbox"], opts, (0,), model.no_face_prior)
        key = f"toolbox (argmax, max_fixations={cap})"
        raw[key] = ev
        out["policies"][key] = {**summary(ev), "provenance_kind": "toolbox-heuristic"}
        print(f"{key:32s} error {ev['mean_grid_error']:.3f} hit {ev['hit_rate']:.3f} fixations {ev['mean_fixations']:.2f}")
    base = raw["toolbox (argmax)"]
    out["vs_toolbox_argmax"] = {
        key: {"grid_error": paired(ev["errors"], base["errors"]),
              "fixations": paired(ev["fixations"], base["fixations"]),
              "fixation_ratio": float(np.mean(ev["fixations"]) / np.mean(base["fixations"]))}
        for key, ev in raw.items() if key != "toolbox (argmax)"
    }
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(required=True)
    t = sub.add_parser("train")
    t.add_argument("--model", required=True)
    t.add_argument("--recording", nargs="+", required=True)
    t.add_argument("--val", type=int, default=150, help="training images held back to choose recipe and epochs")
    t.add_argument("--epochs", type=int, default=100)
    t.add_argument("--every", type=int, default=10)
    t.add_argument("--episodes", type=int, default=150)
    t.add_argument("--recipes", nargs="*", default=None, choices=sorted(RECIPES))
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--fixed", default=None, help="RECIPE:EPOCHS: skip the choice, train this on all images")
    t.add_argument("--out", required=True)
    t.add_argument("--json", default=None)
    t.set_defaults(func=cmd_train)
    s = sub.add_parser("select-seed")
    s.add_argument("--model", required=True)
    s.add_argument("--recording", nargs="+", required=True)
    s.add_argument("--recipe", required=True, choices=sorted(RECIPES))
    s.add_argument("--epochs", type=int, required=True)
    s.add_argument("--seeds", type=int, nargs="+", required=True)
    s.add_argument("--val", type=int, default=150)
    s.add_argument("--split-seed", type=int, default=0, help="seed of the inner-train / validation split")
    s.add_argument("--episodes", type=int, default=150)
    s.add_argument("--out", required=True)
    s.add_argument("--json", default=None)
    s.set_defaults(func=cmd_select_seed)
    c = sub.add_parser("compare")
    c.add_argument("--model", required=True)
    c.add_argument("--recording", nargs="+", required=True)
    c.add_argument("--kernel", action="append", default=[], help="NAME=PATH of a kernel .npz (repeatable)")
    c.add_argument("--training-images", action="store_true", help="allow a recording of training images")
    c.add_argument("--cap", type=int, action="append", default=[],
                   help="also the toolbox heuristic with max_fixations=CAP (repeatable)")
    c.add_argument("--json", default=None)
    c.set_defaults(func=cmd_compare)
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
