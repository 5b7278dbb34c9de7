"""Every shell command in README.md and docs/*.md is one the code accepts (issue 14, part 7).

The commands are read from the ```sh fences (``\\`` continuations joined, ``&&``, ``;`` and
``|`` splitting a line into its commands, leading ``NAME=value`` assignments dropped) and
checked by what they call (after ``nice -n N`` or ``taskset -c CPUS``; a ``.../bin/python`` of
another environment counts as ``python``):

- ``digital-eye ...`` (or ``python -m service ...``): parsed by the real argparse parser,
  so a renamed subcommand or option fails here; the quick ones -- ``detect`` on
  ``photo.jpg`` or ``photos/`` -- are also *run*, in a temporary folder on a test photo;
- ``curl ... http://host/PATH``: PATH and method are routes of the app, and every option
  sent (``-F name=...``, ``?name=...``) is an option of that route;
- ``bash FILE`` / ``pip install -e ".[extra]"`` / ``pytest PATH``: the file, extra, path exist;
- anything else (docker, kubectl, ...) must be in :data:`UNCHECKED`, with why.

Convention: a fence preceded by ``<!-- docs-check: skip REASON -->`` is not checked (none
needs it today); a command line ending in ``# long`` is parsed but never run.
"""

from __future__ import annotations

import functools
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from urllib.parse import parse_qsl, urlsplit

import pytest

from service.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"(?P<before>[^\n]*)\n```(?:sh|bash|shell)\n(?P<body>.*?)```", re.S)
SKIP = re.compile(r"<!--\s*docs-check:\s*skip\b")
UNCHECKED = {
    "docker": "builds and runs images (tests/deploy checks the Dockerfile and compose file)",
    "kubectl": "needs a cluster (tests/deploy renders the kustomize overlays)",
    "base64": "a coreutils helper feeding a curl example",
    "printf": "a shell builtin feeding a curl example",
}


OPERATORS = {"&&", "||", ";", "|", "&", "(", ")", ";;", "|&"}


def _split(line: str) -> list[str]:
    """A shell line's commands (split at ``&&``, ``|``, ``;``, ``&`` and parentheses, outside
    quotes), each re-joined as a string."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    lex.commenters = "#"
    out, cur = [], []
    for token in lex:
        if token in OPERATORS:
            if cur:
                out.append(shlex.join(cur))
            cur = []
        else:
            cur.append(token)
    if cur:
        out.append(shlex.join(cur))
    return out


def _commands() -> list[tuple[str, str]]:
    """``(where, command)`` of every command in the docs' sh fences."""
    out = []
    for doc in DOCS:
        text = doc.read_text()
        for m in FENCE.finditer(text):
            if SKIP.search(m.group("before")):
                continue
            line_no = text[: m.start("body")].count("\n") + 1
            for i, line in enumerate(m.group("body").replace("\\\n", " ").splitlines()):
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                long = line.endswith("# long")
                for part in _split(line):
                    out.append((f"{doc.relative_to(ROOT)}:{line_no + i}", part + ("  # long" if long else "")))
    return out


def _argv(command: str) -> list[str]:
    tokens = shlex.split(command, comments=True)
    while tokens and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", tokens[0]):
        tokens = tokens[1:]
    if tokens[:1] == ["nice"]:
        tokens = tokens[3:] if tokens[1:2] == ["-n"] else tokens[1:]
    if tokens[:2] == ["taskset", "-c"]:  # pinned to cores: the command that follows
        tokens = tokens[3:]
    if tokens[:1] and tokens[0].endswith("/bin/python"):  # the python of another environment
        tokens = ["python", *tokens[1:]]
    return tokens


COMMANDS = _commands()


def _cli_args(argv: list[str]) -> list[str] | None:
    if argv[:1] == ["digital-eye"]:
        return argv[1:]
    if argv[:3] in (["python", "-m", "service"], ["python3", "-m", "service"]):
        return argv[3:]
    return None


def test_the_docs_have_commands():
    assert len([c for _, c in COMMANDS if _argv(c)[:1] == ["digital-eye"]]) > 20


@pytest.mark.parametrize("where, command", COMMANDS, ids=[w for w, _ in COMMANDS])
def test_command_is_accepted(where, command, capsys):
    argv = _argv(command)
    if not argv:
        return
    cli = _cli_args(argv)
    if cli is not None:
        try:
            build_parser().parse_args(cli)
        except SystemExit as exc:
            assert exc.code == 0, f"{where}: `{command}` is refused by the parser: {capsys.readouterr().err}"
        return
    program = argv[0]
    if program == "curl":
        _check_curl(where, argv)
    elif program == "bash":
        assert (ROOT / argv[1]).is_file(), f"{where}: no {argv[1]}"
    elif program == "pip":
        _check_pip(where, argv)
    elif program in ("pytest", "python") and argv[1:3] != ["-m", "service"]:
        # pytest's arguments are test paths; python's first is its script (the rest are the
        # script's own arguments: data and output folders beside the repository, say)
        args = [a for a in argv[1:] if not a.startswith("-")]
        paths = [a for a in (args if program == "pytest" else args[:1]) if "/" in a or a.endswith(".py")]
        for p in paths:
            assert (ROOT / p.split("::")[0]).exists(), f"{where}: no {p}"
    else:
        assert program in UNCHECKED, f"{where}: `{program}` is neither checked here nor in UNCHECKED"


def _check_pip(where: str, argv: list[str]) -> None:
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for arg in argv:
        m = re.search(r"\[([a-z0-9_,-]+)\]", arg)
        if m and (arg.startswith(".") or arg.startswith("digital-eye")):
            for extra in m.group(1).split(","):
                assert extra in extras, f"{where}: no extra {extra!r} in pyproject.toml"


@functools.lru_cache(maxsize=1)
def _routes() -> dict[tuple[str, str], frozenset[str] | None]:
    """``(method, path) -> accepted option names`` from the app's OpenAPI schema (None:
    a route whose options are not checked here)."""
    from service.api.app import create_app
    from service.api.schemas import DetectParams, VisualizeParams

    out: dict[tuple[str, str], frozenset[str] | None] = {}
    for path, ops in create_app().openapi()["paths"].items():
        for method in ops:
            out[(method.upper(), path)] = None
    detect = frozenset(DetectParams.model_fields) | {"image"}
    out[("POST", "/v1/detect")] = detect
    out[("POST", "/v1/detect/batch")] = detect
    out[("POST", "/v1/detect/visualize")] = frozenset(VisualizeParams.model_fields) | {"image"}
    return out


def _check_curl(where: str, argv: list[str]) -> None:
    urls = [a for a in argv if a.startswith("http://") or a.startswith("https://")]
    assert len(urls) == 1, f"{where}: one URL expected in {argv}"
    url = urlsplit(urls[0])
    data_flags = {"-F", "--form", "-d", "--data", "--data-binary", "-T"}
    explicit = argv[argv.index("-X") + 1] if "-X" in argv else None
    method = explicit or ("POST" if data_flags & set(argv) else "GET")
    routes = _routes()
    assert (method, url.path) in routes, f"{where}: no route {method} {url.path}"
    accepted = routes[(method, url.path)]
    sent = [name for name, _ in parse_qsl(url.query)]
    sent += [argv[i + 1].split("=", 1)[0] for i, a in enumerate(argv[:-1]) if a in ("-F", "--form")]
    if accepted is not None:
        unknown = set(sent) - accepted
        assert not unknown, f"{where}: {method} {url.path} has no option {sorted(unknown)}"


# --------------------------------------------------------------------------- run the quick ones


def _runnable(command: str) -> list[str] | None:
    """The CLI arguments of a quick ``detect`` on the docs' example files, else None."""
    if command.rstrip().endswith("# long"):
        return None
    cli = _cli_args(_argv(command))
    if not cli or cli[0] != "detect":
        return None
    paths = [a for a in cli[1:] if not a.startswith("-") and not a.isdigit()]
    known = {"photo.jpg", "photos/", "results.jsonl"}
    if not paths or not set(paths) <= known or "--engine" in cli:
        return None
    return cli


RUNNABLE = [(w, c, _runnable(c)) for w, c in COMMANDS if _runnable(c)]


def test_some_commands_are_run():
    assert len(RUNNABLE) >= 3


@pytest.mark.parametrize("where, command, cli", RUNNABLE, ids=[w for w, _, _ in RUNNABLE])
def test_quick_command_runs(where, command, cli, tmp_path):
    from matplotlib import cbook  # a declared test dependency: grace_hopper.jpg

    photo = Path(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False))
    shutil.copy(photo, tmp_path / "photo.jpg")
    (tmp_path / "photos").mkdir()
    shutil.copy(photo, tmp_path / "photos" / "one.jpg")
    r = subprocess.run([sys.executable, "-m", "service", *cli, *(["--no-progress"] if "--out" in cli else [])],
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{where}: `{command}` failed:\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr
    if "--out" in cli:
        assert (tmp_path / cli[cli.index("--out") + 1]).read_text().count("\n") == 1
    else:
        assert r.stdout.strip()
