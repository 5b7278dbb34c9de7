"""Print the README's results tables (markdown) from the summaries in ``loadtests/results/``.

Example
-------
::

    python loadtests/report.py            # compare_summary.json, mixed_summary.json, overhead.json, soak_summary.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS  # noqa: E402


def _load(name: str) -> dict[str, Any] | None:
    path = RESULTS / name
    return json.loads(path.read_text()) if path.is_file() else None


def load_table(summary: dict[str, Any]) -> str:
    """One row per request name: req/s, client p50/p95/p99, failures, server search p50,
    client minus server search p50, server CPU per request."""
    lines = [
        "| request | req/s | p50 ms | p95 ms | p99 ms | p99/p50 | failures | server search p50 ms | client − search p50 ms | server CPU ms/request |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, c in summary["combined"].items():
        p = c["client_ms"]
        cpu = c.get("server_cpu_ms_per_request")
        lines.append(
            f"| `{name}` | {c['rps']:.2f} | {p['p50']:.0f} | {p['p95']:.0f} | {p['p99']:.0f} | "
            f"{p['p99'] / p['p50']:.2f} | {c['failures']} / {c['requests']} ({100 * c['failure_rate']:.1f} %) | "
            f"{_f(c.get('server_search_ms_p50'))} | {_f(c.get('client_minus_search_ms_p50'))} | {_f(cpu)} |"
        )
    return "\n".join(lines)


def _f(x: Any) -> str:
    return "–" if x is None else f"{x:.1f}"


def main() -> int:
    """Print every table whose summary exists."""
    for name in ("compare_summary.json", "mixed_summary.json"):
        s = _load(name)
        if s:
            cfg = s["config"]
            print(f"### {s['scenario']} ({s['started_utc']}, model {s['model']['name']} {s['model']['version']})\n")
            print(f"{cfg['workers']} workers × {cfg['threads_per_worker']} search thread, {cfg['users']} users, "
                  f"spawn {cfg['spawn_rate']}/s, {cfg['duration_s']} s per run, first {cfg['warmup_s']} s left out, "
                  f"{cfg['order']}; load average before {s['machine_before']['loadavg_1_5_15']}, "
                  f"after {s['machine_after']['loadavg_1_5_15']}.\n")
            print(load_table(s))
            if s.get("targets"):
                print(f"\ntargets: `{json.dumps(s['targets'])}`")
            print()
    o = _load("overhead.json")
    if o:
        m, ov, cpu = o["median_ms"], o["overhead_ms_p50"], o["cpu_overhead_ms_p50"]
        print(f"### overhead ({o['image']['source']}, {o['requests']} sequential requests, trace={o['trace']}, "
              f"model {o['model']['name']}; load average {o['machine_before']['loadavg_1_5_15']})\n")
        print("| median | wall ms | CPU ms |\n| --- | ---: | ---: |")
        print(f"| in-process `search` | {m['engine_ms']:.2f} | {m['engine_cpu_ms']:.2f} |")
        print(f"| client-observed request | {m['client_ms']:.2f} | server {m['server_cpu_ms']:.2f} + client {m['client_cpu_ms']:.2f} |")
        print(f"| server `decode_ms` | {m['decode_ms']:.2f} | |")
        print(f"| server `search_ms` | {m['search_ms']:.2f} | |")
        print(f"| server `total_ms` | {m['total_ms']:.2f} | |")
        print(f"| **overhead** (client − in-process) | **{ov['client_minus_engine']:.2f}** | "
              f"**{cpu['server_cpu_minus_engine_cpu']:.2f}** (server) |")
        print(f"\nwall breakdown (p50 ms): {json.dumps(ov)}; target ≤ {o['target_ms']} ms: "
              f"{'met' if o['target_met'] else 'missed'}\n")
    k = _load("soak_summary.json")
    if k:
        print(f"### soak ({k['started_utc']}, model {k['model']['name']}): {k['requests_done']} requests in "
              f"{k['elapsed_s']:.0f} s ({k['rps']} req/s), {k['config']['workers']} workers, concurrency "
              f"{k['config']['concurrency']}, warm-up {k['config']['warmup_requests']} requests\n")
        print("| worker | RSS first MiB | after warm-up | end | peak | growth after warm-up | slope MiB / 10k req |")
        print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
        for i, (pid, w) in enumerate(k["workers"].items()):
            print(f"| {i + 1} (pid {pid}) | {w['rss_first_mb']} | {w['rss_after_warmup_mb']} | {w['rss_end_mb']} | "
                  f"{w['rss_peak_mb']} | {100 * w['growth_after_warmup']:+.1f} % | {w['slope_mb_per_10k_requests']} |")
        print(f"\nunexpected statuses: {k['unexpected_statuses']}; workers restarted: {k['workers_restarted'] or 'none'}; "
              f"flat (< {100 * k['growth_limit']:.0f} %): {k['flat']}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
