"""Fixtures of the API tests: apps with the real engine (on an untrained model, so no
fitted files are needed) or a scripted fake, and images generated in code or taken from
test dependencies (scikit-image's astronaut, matplotlib's Grace Hopper) -- never copied
into the repo."""

from __future__ import annotations

from typing import Callable, Iterator

import pytest
from fastapi.testclient import TestClient
from PIL import Image

from service.api.app import create_app
from service.api.engine import Engine

from .helpers import FakeEngineControl, encode, settings


@pytest.fixture(scope="session")
def grace_hopper_jpeg() -> bytes:
    """A real 512 x 600 RGB JPEG photo of a face (matplotlib's sample data)."""
    from matplotlib import cbook  # a declared test dependency: missing is an error, not a skip
    with open(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False), "rb") as f:
        return f.read()


@pytest.fixture(scope="session")
def astronaut() -> Image.Image:
    """scikit-image's astronaut, shrunk to 256 x 256 RGB to keep searches quick."""
    from skimage import data  # a declared test dependency
    return Image.fromarray(data.astronaut()).resize((256, 256), Image.Resampling.BILINEAR)


@pytest.fixture(scope="session")
def astronaut_png(astronaut: Image.Image) -> bytes:
    return encode(astronaut, "PNG")


@pytest.fixture(scope="session")
def astronaut_jpeg(astronaut: Image.Image) -> bytes:
    return encode(astronaut, "JPEG", quality=90)


@pytest.fixture(scope="session")
def real_engine() -> Engine:
    """The real engine on an untrained (flat-table) model: real code, no fitted files."""
    from service.eye.model import untrained_model

    return Engine.from_model(untrained_model())


@pytest.fixture(scope="session")
def client(real_engine: Engine) -> Iterator[TestClient]:
    """A started app (lifespan run: model set, self-test passed) with the real engine."""
    with TestClient(create_app(settings(), real_engine)) as c:
        yield c


@pytest.fixture
def make_client() -> Iterator[Callable[..., TestClient]]:
    """``make_client(engine=None, **settings)``: a started app with the given settings."""
    opened: list[TestClient] = []

    def make(engine: Engine | None = None, raise_server_exceptions: bool = True, **kw) -> TestClient:
        c = TestClient(create_app(settings(**kw), engine), raise_server_exceptions=raise_server_exceptions)
        c.__enter__()
        opened.append(c)
        return c

    yield make
    for c in opened:
        c.__exit__(None, None, None)


@pytest.fixture
def fake() -> FakeEngineControl:
    return FakeEngineControl()
