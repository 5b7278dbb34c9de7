"""The worker processes of a server started with several workers.

``digital-eye serve --workers N`` (see :mod:`service.api.commands`) runs uvicorn's
supervisor, which spawns the N workers as its child processes; multiprocessing's resource
tracker is a child too and serves nothing. :func:`worker_pids` reads that layout back from
``/proc`` (Linux). The load tools (``loadtests/``) sample each worker's memory and CPU
with it, and the robustness tests check with it that no worker was replaced.
"""

from __future__ import annotations

from pathlib import Path

PROC = Path("/proc")


def child_pids(pid: int) -> list[int]:
    """PIDs of the direct children of ``pid``, sorted."""
    kids = []
    for entry in PROC.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # the ppid is the 2nd field after the ")" that closes the command name
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid:
            kids.append(int(entry.name))
    return sorted(kids)


def worker_pids(server_pid: int) -> list[int]:
    """PIDs of uvicorn's worker processes under ``server_pid`` (multiprocessing's
    resource tracker excluded).

    Parameters
    ----------
    server_pid : int
        The ``serve`` process (uvicorn's supervisor).
    """
    out = []
    for pid in child_pids(server_pid):
        try:
            cmdline = (PROC / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if "resource_tracker" in cmdline:
            continue
        out.append(pid)
    return out
