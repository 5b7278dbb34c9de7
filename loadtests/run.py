"""Headless load runs: start the service, run locust with fixed users / spawn rate /
duration, write locust's CSVs, one row per request, a summary JSON and a plot.

Scenarios
---------
``compare``
    ``method=mipomdp`` alone, then ``method=full`` alone, back to back against the same
    server with the same users, spawn rate and duration (``--rounds`` alternates them
    that many times, so a change in the shared machine's background load hits both).
``mixed``
    One run of the weighted mix of ``loadtests/locustfile.py`` (detect mipomdp, detect
    full, visualize, health; ``--mix`` to change it).

Examples
--------
::

    python loadtests/run.py --scenario compare --workers 2 --users 8 --spawn-rate 8 --duration 60
    python loadtests/run.py --scenario mixed --duration 60

Outputs (``--tag``, default the scenario, names them):

- ``loadtests/results/<tag>_<run>_{stats,stats_history,failures,exceptions}.csv`` (locust)
- ``loadtests/results/<tag>_<run>_requests.csv`` (every request: client ms, server timings)
- ``loadtests/results/<tag>_summary.json``
- ``docs/figures/load_<tag>.png``

All traffic goes to the server this command starts on 127.0.0.1; every run is bounded by
``--duration`` and ``--max-requests``.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (  # noqa: E402
    DEFAULT_MIX,
    FIGURES,
    REPO,
    RESULTS,
    Server,
    check_loopback,
    cpu_seconds,
    machine_info,
    percentiles,
    write_json,
)

LOCUSTFILE = Path(__file__).resolve().parent / "locustfile.py"
TARGET_SPEEDUP = 2.0
"""mipomdp must sustain at least this multiple of full's requests/s."""
TARGET_TAIL = 3.0
"""p99 must be at most this multiple of p50."""


def run_locust(base: str, tag: str, mix: str, users: int, spawn_rate: float, duration_s: int,
               max_requests: int, extra_env: dict[str, str] | None = None) -> Path:
    """One headless locust run against ``base``; returns the per-request CSV.

    Parameters
    ----------
    base : str
        ``http://127.0.0.1:<port>`` (loopback only).
    tag : str
        Prefix of the output files under :data:`RESULTS`.
    mix : str
        ``DE_LOAD_MIX`` (task weights).
    users : int
    spawn_rate : float
        Users started per second.
    duration_s : int
        Run time; locust stops by itself then.
    max_requests : int
        Stop earlier after this many requests.
    extra_env : dict, optional
        More ``DE_LOAD_*`` variables.
    """
    check_loopback(base)
    RESULTS.mkdir(parents=True, exist_ok=True)
    records = RESULTS / f"{tag}_requests.csv"
    env = {**os.environ, "DE_LOAD_MIX": mix, "DE_LOAD_RECORDS": str(records),
           "DE_LOAD_MAX_REQUESTS": str(max_requests), **(extra_env or {})}
    cmd = [sys.executable, "-m", "locust", "-f", str(LOCUSTFILE), "--headless",
           "-u", str(users), "-r", str(spawn_rate), "-t", f"{duration_s}s", "--host", base,
           "--csv", str(RESULTS / tag), "--stop-timeout", "30", "--loglevel", "WARNING",
           "--exit-code-on-error", "0", "--reset-stats"]
    print(f"\n=== {tag}: {mix}, {users} users, spawn {spawn_rate}/s, {duration_s} s ===", flush=True)
    subprocess.run(cmd, env=env, cwd=REPO, check=True, timeout=duration_s + 180)
    return records


def read_records(path: Path) -> list[dict[str, Any]]:
    """The rows of a per-request CSV, numbers as floats (``nan`` where empty)."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            for k in ("t_s", "client_ms", "decode_ms", "search_ms", "total_ms", "n_fixations"):
                r[k] = float(r[k]) if r[k] not in ("", None) else float("nan")
            r["ok"] = r["ok"] == "1"
            r["status"] = int(r["status"])
            rows.append(r)
    return rows


def summarise(rows: list[dict[str, Any]], warmup_s: float) -> dict[str, Any]:
    """Per request name: throughput, client latency percentiles, failures, server timings.

    Requests that ended in the first ``warmup_s`` seconds are left out (start-up and
    user spawning); throughput is counted over the rest of the run.
    """
    if not rows:
        return {}
    t_end = max(r["t_s"] for r in rows)
    t_start = min(r["t_s"] for r in rows) + warmup_s
    kept = [r for r in rows if r["t_s"] >= t_start]
    window = max(1e-9, t_end - t_start)
    out: dict[str, Any] = {"window_s": round(window, 2), "requests_total": len(rows)}
    names = sorted({r["name"] for r in kept})
    by_name: dict[str, Any] = {}
    for name in names:
        rs = [r for r in kept if r["name"] == name]
        by_name[name] = _stats(rs, window)
        classes = sorted({r["size_class"] for r in rs if r["size_class"]})
        if len(classes) > 1:
            by_name[name]["by_size_class"] = {c: _stats([r for r in rs if r["size_class"] == c], window)
                                              for c in classes}
    out["by_name"] = by_name
    out["all"] = _stats(kept, window)
    return out


def _stats(rs: list[dict[str, Any]], window: float) -> dict[str, Any]:
    client = np.array([r["client_ms"] for r in rs])
    fails = sum(not r["ok"] for r in rs)
    s: dict[str, Any] = {
        "requests": len(rs),
        "failures": fails,
        "failure_rate": round(fails / len(rs), 5) if rs else None,
        "rps": round(len(rs) / window, 3),
        "client_ms": {**percentiles(client), "mean": round(float(client.mean()), 2) if rs else None},
    }
    ok = [r for r in rs if r["ok"] and not np.isnan(r["search_ms"])]
    if ok:
        decode = np.array([r["decode_ms"] for r in ok])
        search = np.array([r["search_ms"] for r in ok])
        total = np.array([r["total_ms"] for r in ok])
        cl = np.array([r["client_ms"] for r in ok])
        s["server_ms"] = {
            "decode_p50": round(float(np.median(decode)), 2),
            "search_p50": round(float(np.median(search)), 2),
            "search": percentiles(search),
            "total_p50": round(float(np.median(total)), 2),
        }
        s["client_minus_search_ms_p50"] = round(float(np.median(cl - search)), 2)
        s["client_minus_server_total_ms_p50"] = round(float(np.median(cl - total)), 2)
        s["fixations_mean"] = round(float(np.nanmean([r["n_fixations"] for r in ok])), 2)
    return s


def plot(summary: dict[str, Any], rows_by_run: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Throughput, latency percentiles, and client latency vs server search time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = summary["combined"]
    names = [n for n in ("detect mipomdp", "detect full", "visualize", "healthz") if n in stats]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    colors = {"detect mipomdp": "tab:blue", "detect full": "tab:orange", "visualize": "tab:green",
              "healthz": "tab:gray"}
    ax = axes[0]
    ax.bar(names, [stats[n]["rps"] for n in names], color=[colors[n] for n in names])
    ax.set_ylabel("requests / s")
    ax.set_title("throughput")
    ax = axes[1]
    x = np.arange(3)
    width = 0.8 / max(1, len(names))
    for i, n in enumerate(names):
        p = stats[n]["client_ms"]
        ax.bar(x + i * width, [p["p50"], p["p95"], p["p99"]], width, label=n, color=colors[n])
    ax.set_xticks(x + width * (len(names) - 1) / 2, ["p50", "p95", "p99"])
    ax.set_ylabel("client-observed latency, ms")
    ax.set_yscale("log")
    ax.set_title("latency percentiles")
    ax.legend(fontsize=8)
    ax = axes[2]
    for n in ("detect mipomdp", "detect full"):
        rs = [r for rows in rows_by_run.values() for r in rows if r["name"] == n and r["ok"]]
        if not rs:
            continue
        cl = np.sort([r["client_ms"] for r in rs])
        se = np.sort([r["search_ms"] for r in rs])
        q = np.linspace(0, 1, len(cl))
        ax.plot(cl, q, color=colors[n], label=f"{n}: client")
        ax.plot(se, q, color=colors[n], ls="--", label=f"{n}: server search")
    ax.set_xscale("log")
    ax.set_xlabel("ms")
    ax.set_ylabel("fraction of requests")
    ax.set_title("client latency vs server search time (CDF)")
    ax.legend(fontsize=8)
    cfg = summary["config"]
    fig.suptitle(f"{summary['tag']}: {cfg['workers']} workers, {cfg['users']} users, "
                 f"{cfg['duration_s']} s per run, model {summary['model'].get('name')}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run the scenario, write the outputs; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", choices=("compare", "mixed"), default="compare")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--users", type=int, default=8)
    p.add_argument("--spawn-rate", type=float, default=8.0)
    p.add_argument("--duration", type=int, default=30, help="seconds per locust run")
    p.add_argument("--rounds", type=int, default=1, help="compare: alternate mipomdp/full this many times")
    p.add_argument("--warmup", type=float, default=5.0, help="seconds left out at the start of each run")
    p.add_argument("--max-requests", type=int, default=100_000, help="stop a run after this many requests")
    p.add_argument("--mix", default=None, help="mixed: task weights (DE_LOAD_MIX)")
    p.add_argument("--model", type=Path, default=None, help="model folder (default: DIGITAL_EYE_MODEL_DIR or embedded)")
    p.add_argument("--tag", default=None, help="output name (default: the scenario)")
    args = p.parse_args(argv)
    if args.rounds < 1 or args.duration < 1 or args.users < 1:
        p.error("--rounds, --duration and --users must be >= 1")
    tag = args.tag or args.scenario

    if args.scenario == "compare":
        plan = [(f"{tag}_{m}{'' if args.rounds == 1 else f'_r{i + 1}'}", f"{m}=1")
                for i in range(args.rounds) for m in ("mipomdp", "full")]
    else:
        plan = [(f"{tag}_mix", args.mix or DEFAULT_MIX)]

    before = machine_info()
    rows_by_run: dict[str, list[dict[str, Any]]] = {}
    runs: dict[str, Any] = {}
    t0 = time.time()
    with Server(workers=args.workers, model_dir=args.model) as server:
        info = server.info()
        pids = server.worker_pids()
        for run_tag, mix in plan:
            cpu0 = {pid: cpu_seconds(pid) for pid in pids}
            records = run_locust(server.base, run_tag, mix, args.users, args.spawn_rate,
                                 args.duration, args.max_requests)
            cpu = {str(pid): round(cpu_seconds(pid) - cpu0[pid], 2) for pid in pids}
            rows = read_records(records)
            rows_by_run[run_tag] = rows
            runs[run_tag] = {"mix": mix, "loadavg_after": machine_info()["loadavg_1_5_15"],
                             "worker_cpu_s": cpu,
                             "server_cpu_ms_per_request": round(1000 * sum(cpu.values()) / max(1, len(rows)), 2),
                             **summarise(rows, args.warmup)}
    combined = _combine(runs)
    summary: dict[str, Any] = {
        "tag": tag,
        "scenario": args.scenario,
        "command": "python loadtests/run.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t0)),
        "config": {"workers": args.workers, "threads_per_worker": info["limits"]["threads"],
                   "users": args.users, "spawn_rate": args.spawn_rate, "duration_s": args.duration,
                   "rounds": args.rounds, "warmup_s": args.warmup,
                   "order": "back to back, alternating" if args.scenario == "compare" else "one mixed run"},
        "model": {"name": info["model"]["name"], "version": info["model"]["version"]},
        "machine_before": before,
        "machine_after": machine_info(),
        "combined": combined,
        "runs": runs,
    }
    if args.scenario == "compare":
        summary["targets"] = _targets(combined)
    out = RESULTS / f"{tag}_summary.json"
    write_json(out, summary)
    plot(summary, rows_by_run, FIGURES / f"load_{tag}.png")
    print(f"\nwrote {out.relative_to(REPO)} and docs/figures/load_{tag}.png")
    _print_table(combined)
    if "targets" in summary:
        for k, v in summary["targets"].items():
            print(f"  {k}: {v}")
    return 0


def _combine(runs: dict[str, Any]) -> dict[str, Any]:
    """Per request name over all runs: requests/s averaged over the runs that had it;
    percentiles pooled from their per-request rows would need the rows, so the p-values
    are request-weighted means of the runs' (equal to them for one round)."""
    out: dict[str, Any] = {}
    names = sorted({n for r in runs.values() for n in r.get("by_name", {})})
    for n in names:
        parts = [r["by_name"][n] for r in runs.values() if n in r.get("by_name", {})]
        reqs = sum(p["requests"] for p in parts)
        fails = sum(p["failures"] for p in parts)
        wmean = lambda f: round(sum(f(p) * p["requests"] for p in parts) / reqs, 2)  # noqa: E731
        c: dict[str, Any] = {
            "requests": reqs,
            "failures": fails,
            "failure_rate": round(fails / reqs, 5),
            "rps": round(float(np.mean([p["rps"] for p in parts])), 3),
            "client_ms": {q: wmean(lambda p, q=q: p["client_ms"][q]) for q in ("p50", "p95", "p99")},
        }
        if all("server_ms" in p for p in parts):
            c["server_search_ms_p50"] = wmean(lambda p: p["server_ms"]["search_p50"])
            c["server_decode_ms_p50"] = wmean(lambda p: p["server_ms"]["decode_p50"])
            c["client_minus_search_ms_p50"] = wmean(lambda p: p["client_minus_search_ms_p50"])
            c["fixations_mean"] = wmean(lambda p: p["fixations_mean"])
        cpu = [r["server_cpu_ms_per_request"] for r in runs.values()
               if list(r.get("by_name", {})) == [n]]  # single-task runs only
        if cpu:
            c["server_cpu_ms_per_request"] = round(float(np.mean(cpu)), 2)
        out[n] = c
    return out


def _targets(combined: dict[str, Any]) -> dict[str, Any]:
    m, f = combined.get("detect mipomdp"), combined.get("detect full")
    if not (m and f):
        return {}
    speedup = m["rps"] / f["rps"] if f["rps"] else float("inf")
    tail = {n: round(c["client_ms"]["p99"] / c["client_ms"]["p50"], 2) for n, c in
            (("detect mipomdp", m), ("detect full", f))}
    cpu = {}
    if "server_cpu_ms_per_request" in m and "server_cpu_ms_per_request" in f:
        cpu = {"cpu_ratio_full_over_mipomdp": round(f["server_cpu_ms_per_request"] / m["server_cpu_ms_per_request"], 2)}
    return {
        "throughput_ratio_mipomdp_over_full": round(speedup, 2),
        **cpu,
        "throughput_target_met": speedup >= TARGET_SPEEDUP,
        "p99_over_p50": tail,
        "tail_target_met": {n: t <= TARGET_TAIL for n, t in tail.items()},
        "zero_failures": m["failures"] == 0 and f["failures"] == 0,
    }


def _print_table(combined: dict[str, Any]) -> None:
    print(f"\n{'request':16} {'req/s':>8} {'p50':>8} {'p95':>8} {'p99':>8} {'fail %':>7} {'search p50':>11} {'cpu ms/req':>10}")
    for n, c in combined.items():
        p = c["client_ms"]
        print(f"{n:16} {c['rps']:8.2f} {p['p50']:8.1f} {p['p95']:8.1f} {p['p99']:8.1f} "
              f"{100 * c['failure_rate']:7.2f} {c.get('server_search_ms_p50', float('nan')):11.1f} "
              f"{c.get('server_cpu_ms_per_request', float('nan')):10.1f}")


if __name__ == "__main__":
    raise SystemExit(main())
