"""The repository itself: no machine paths in tracked files, a light docs/ + loadtests/,
and no link in the docs to a file that is not there (issue 11, item 8)."""

from __future__ import annotations

import gzip
import json
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

MACHINE_ROOTS = ("work", "root", "home", "tmp")
"""Top-level folders whose absolute paths belong to one machine (this file never spells such
a path out: :func:`absolute` builds the examples, so the check can cover this file too)."""


def absolute(root: str, rest: str) -> str:
    """``/ROOT/REST``: an absolute path under one of :data:`MACHINE_ROOTS`."""
    return f"/{root}/{rest}"


MACHINE_PATH = re.compile(r"(?<![\w.~/-])/(?:" + "|".join(MACHINE_ROOTS) + r")/[^\s\"'`)\]]*")
"""An absolute path under a machine root (not one nested deeper, e.g. under ``/var``, and not
a relative ``../``)."""

SCRATCH = MACHINE_ROOTS[3]
RUNTIME_SCRATCH = {
    ("Dockerfile", absolute(SCRATCH, "requirements.txt")): "written and read inside the image build, not on this machine",
    ("scripts/container_test.sh", absolute(SCRATCH, "digital-eye-ct-apt.log")): "the log the script writes while it runs",
    ("scripts/readme_figure.sh", absolute(SCRATCH, "readme_figure_server.log")): "the server log the script writes while it runs",
}
"""Scratch files a script or the image build writes at run time: not a record of where
something was made. Exact (file, path) pairs, so any new absolute path still fails."""

LIGHT_FOLDERS = ("docs", "loadtests")
LIGHT_LIMIT_BYTES = 5_000_000
"""Tracked files under docs/ and loadtests/ together stay under 5 MB: summaries, figures
and gzipped rows only (per-image rows and raw CSVs are made again by the recorded commands)."""


def tracked(*paths: str) -> list[Path]:
    """Tracked files (``git ls-files``) that exist in the working tree."""
    out = subprocess.run(["git", "ls-files", "-z", "--", *paths], cwd=REPO, capture_output=True, check=True).stdout
    files = [REPO / p for p in out.decode().split("\0") if p]
    return [f for f in files if f.is_file()]


def text_of(path: Path) -> str | None:
    """The file's text, or None for a binary file (a NUL byte, or not UTF-8)."""
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def machine_paths(files: list[Path], root: Path = REPO) -> list[str]:
    """``file:line: path`` for every absolute machine path not in :data:`RUNTIME_SCRATCH`."""
    found = []
    for f in files:
        text = text_of(f)
        if text is None:
            continue
        rel = f.relative_to(root).as_posix()
        for n, line in enumerate(text.splitlines(), 1):
            for m in MACHINE_PATH.finditer(line):
                if (rel, m.group(0)) not in RUNTIME_SCRATCH:
                    found.append(f"{rel}:{n}: {m.group(0)}")
    return found


def test_the_pattern_finds_machine_paths_and_nothing_else(tmp_path):
    w, r, h, t = MACHINE_ROOTS
    bad = [absolute(w, "scenes/a"), absolute(r, "c.npz"), absolute(h, "u/x"), absolute(t, "y")]
    f = tmp_path / "x.md"
    f.write_text(f"--data {bad[0]} --stats {bad[1]}\n`{bad[2]}` and \"{bad[3]}\"\n"
                 f"fine: ../shared/datasets, /var{absolute(t, 'z')}, docs/{t}/q, models/genki-cnn, http://h{absolute(t, 'x')}\n")
    (tmp_path / "Dockerfile").write_text(f"RUN cat {absolute(t, 'requirements.txt')} {absolute(t, 'other.txt')}\n")
    (tmp_path / "blob.bin").write_bytes(b"\0" + absolute(w, "x").encode())
    found = machine_paths([f, tmp_path / "Dockerfile", tmp_path / "blob.bin"], root=tmp_path)
    assert found == [f"x.md:1: {bad[0]}", f"x.md:1: {bad[1]}", f"x.md:2: {bad[2]}", f"x.md:2: {bad[3]}",
                     f"Dockerfile:1: {absolute(t, 'other.txt')}"]


def test_no_tracked_file_names_a_machine_path():
    found = machine_paths(tracked())
    assert not found, (
        "absolute paths of a machine in tracked files (record paths relative to the repository "
        "or to the data folder):\n" + "\n".join(found)
    )


def test_docs_and_loadtests_are_light():
    files = tracked(*LIGHT_FOLDERS)
    sizes = sorted(((f.stat().st_size, f.relative_to(REPO).as_posix()) for f in files), reverse=True)
    total = sum(s for s, _ in sizes)
    biggest = "\n".join(f"{s:>10}  {p}" for s, p in sizes[:10])
    assert total < LIGHT_LIMIT_BYTES, f"tracked docs/ + loadtests/ weigh {total} bytes; the biggest:\n{biggest}"


def test_no_per_image_rows_or_raw_csvs_are_tracked():
    names = [f.relative_to(REPO).as_posix() for f in tracked(*LIGHT_FOLDERS)]
    heavy = [n for n in names if n.endswith(".images.json") or n.endswith(".csv")]
    assert not heavy, f"per-image rows / raw CSVs are made by the recorded commands, not committed: {heavy}"


LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")
RESULT_REF = re.compile(r"(?<![\w/.-])((?:docs|loadtests)/(?:results|figures)/[\w.-]+\.(?:json|gz|png|npz))")


@pytest.mark.parametrize("doc", [p.relative_to(REPO).as_posix() for p in tracked("*.md")])
def test_docs_link_only_to_files_that_exist(doc):
    path = REPO / doc
    text = path.read_text()
    missing = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        if not (path.parent / target).exists():
            missing.append(target)
    for ref in RESULT_REF.findall(text):
        placeholder = "*" in ref or re.search(r"\b[A-Z]{3,}\b", ref)  # docs/results/NAME.json
        if not placeholder and not (REPO / ref).exists():
            missing.append(ref)
    assert not missing, f"{doc} links to missing files: {missing}"


@pytest.mark.parametrize("rows", [p.relative_to(REPO).as_posix() for p in tracked("docs/results/*.images.json.gz")])
def test_committed_rows_are_read_by_summarize_benchmark(rows, capsys):
    """The gzipped rows a figure is drawn from are what ``summarize-benchmark`` reads."""
    from service.cli import main

    with gzip.open(REPO / rows, "rt") as fh:
        n = len({r["file"] for r in json.load(fh)})
    assert main(["summarize-benchmark", str(REPO / rows)]) == 0
    assert f"{n} images with a face of >= 0 px" in capsys.readouterr().out
