"""The shared command-line helpers: recorded command lines carry no absolute path of this machine."""

import argparse
import os

import pytest

from service.commandline import (
    add_search_arguments,
    command_line,
    parse_size,
    relative_path,
    search_options,
)
from service.eye.results import SearchOptions


def test_absolute_paths_are_recorded_relative_to_the_base(tmp_path):
    base = tmp_path / "repo"
    argv = ["benchmark", "--data", str(tmp_path / "shared" / "genki"), f"--json={base / 'docs' / 'r.json'}",
            "--model", f"cnn={base / 'models' / 'genki-cnn'}", "--limit", "10"]
    line = command_line(argv, base=base)
    assert line == ("digital-eye benchmark --data ../shared/genki --json=docs/r.json "
                    "--model cnn=models/genki-cnn --limit 10")
    assert str(tmp_path) not in line


def test_the_default_base_is_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = command_line(["evaluate", "--data", str(tmp_path / "data set"), "--model", "models/genki-haar"])
    # relative arguments are kept as typed; a space is shell-quoted
    assert line == "digital-eye evaluate --data 'data set' --model models/genki-haar"
    assert relative_path(tmp_path / "m") == "m"
    assert relative_path("../shared/datasets/genki_szsl") == "../shared/datasets/genki_szsl"
    outside = relative_path(tmp_path.parent / "elsewhere")
    assert not os.path.isabs(outside) and outside == os.path.join("..", "elsewhere")


def test_the_command_line_defaults_to_sys_argv(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.argv", ["/some/bin/digital-eye", "fit", "--out", str(tmp_path / "m")])
    assert command_line() == "digital-eye fit --out m"


def test_a_script_records_itself_as_the_program(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    line = command_line(["--json", str(tmp_path / "out.json")], program="python scripts/pool_track_runs.py")
    assert line == "python scripts/pool_track_runs.py --json out.json"


def test_search_options_round_trip_the_parser_defaults():
    p = argparse.ArgumentParser()
    add_search_arguments(p)
    options = search_options(p.parse_args([]), seed=3)
    assert options == SearchOptions(seed=3, trace=False)
    options = search_options(p.parse_args(["--policy", "map", "--no-repeat-stop", "--fallback", "full"]))
    assert (options.policy, options.stop_on_repeat, options.fallback) == ("map", False, "full")


@pytest.mark.parametrize("text", ["1920", "axb", "10x10", "64x-1"])
def test_parse_size_rejects_malformed_and_small_sizes_naming_the_option(text):
    with pytest.raises(ValueError, match="--max-patch"):
        parse_size(text, option="--max-patch")


def test_parse_size_reads_width_by_height():
    assert parse_size(" 320X240 ", min_side=8) == (320, 240)
