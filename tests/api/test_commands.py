"""`digital-eye serve`: flags, defaults from the settings, how uvicorn is started."""

from __future__ import annotations

import argparse

import pytest

from service.api import commands


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="digital-eye")
    commands.register(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["serve", *argv])


@pytest.fixture
def model_dir(tmp_path_factory):
    from service.eye.model import untrained_model

    folder = tmp_path_factory.mktemp("model")
    untrained_model().save(folder)
    return folder


@pytest.fixture
def uvicorn_calls(monkeypatch, model_dir):
    import uvicorn

    calls = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: calls.append((app, kw)))
    for var in ("DIGITAL_EYE_HOST", "DIGITAL_EYE_PORT", "DIGITAL_EYE_WORKERS", "DIGITAL_EYE_THREADS",
                "DIGITAL_EYE_MODEL_DIR", "PROMETHEUS_MULTIPROC_DIR"):
        monkeypatch.setenv(var, "")  # so that the undo also removes what serve() sets
        monkeypatch.delenv(var)
    monkeypatch.setenv("DIGITAL_EYE_MODEL_DIR", str(model_dir))
    return calls


def test_one_worker_serves_an_app_built_in_process(uvicorn_calls):
    from fastapi import FastAPI

    args = _parse("--port", "9123")
    assert args.func is commands.serve
    assert commands.serve(args) == 0
    (app, kw), = uvicorn_calls
    assert isinstance(app, FastAPI)
    assert kw["host"] == "127.0.0.1" and kw["port"] == 9123 and "workers" not in kw


def test_defaults_come_from_the_environment(uvicorn_calls, monkeypatch):
    monkeypatch.setenv("DIGITAL_EYE_HOST", "0.0.0.0")
    monkeypatch.setenv("DIGITAL_EYE_PORT", "9555")
    commands.serve(_parse())
    (_, kw), = uvicorn_calls
    assert (kw["host"], kw["port"]) == ("0.0.0.0", 9555)


def test_several_workers_use_the_import_string_factory(uvicorn_calls, monkeypatch, model_dir):
    import os

    seen = {}
    import uvicorn

    def fake_run(app, **kw):
        seen.update(app=app, kw=kw, env=dict(os.environ))
        assert os.path.isdir(os.environ["PROMETHEUS_MULTIPROC_DIR"])

    monkeypatch.setattr(uvicorn, "run", fake_run)
    commands.serve(_parse("--workers", "2", "--model", str(model_dir)))
    assert seen["app"] == "service.api.app:app_from_env"
    assert seen["kw"]["factory"] is True and seen["kw"]["workers"] == 2
    assert seen["env"]["DIGITAL_EYE_MODEL_DIR"] == str(model_dir)
    assert int(seen["env"]["DIGITAL_EYE_THREADS"]) >= 1
    assert not os.path.exists(seen["env"]["PROMETHEUS_MULTIPROC_DIR"])  # cleaned up after


def test_zero_workers_is_refused(uvicorn_calls):
    with pytest.raises(ValueError):
        commands.serve(_parse("--workers", "0"))


def test_a_missing_model_fails_before_uvicorn_starts(uvicorn_calls, tmp_path):
    with pytest.raises(FileNotFoundError, match="no model at"):
        commands.serve(_parse("--model", str(tmp_path / "nothing")))
    assert uvicorn_calls == []
