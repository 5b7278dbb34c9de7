"""Fixtures of the API tests: apps with the real engine, on an untrained model (so no
fitted files are needed) or on a small made-up model with a scripted test detector
(:class:`~tests.api.helpers.SquareDetector`), and images generated in code or taken from
test dependencies (scikit-image's astronaut, matplotlib's Grace Hopper) -- never copied
into the repo."""

from __future__ import annotations

from typing import Callable, Iterator

import pytest
from fastapi.testclient import TestClient
from PIL import Image

from service.api.app import create_app
from service.engine.backend import Backend

from .helpers import DetectorControl, encode, settings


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
def real_backend() -> Backend:
    """The real engine on an untrained (flat-table) model: real code, no fitted files."""
    from service.eye.model import untrained_model

    return Backend(untrained_model())


@pytest.fixture(scope="session")
def client(real_backend: Backend) -> Iterator[TestClient]:
    """A started app (lifespan run: model set, self-test passed) with the real engine."""
    with TestClient(create_app(settings(), real_backend)) as c:
        yield c


@pytest.fixture
def make_client() -> Iterator[Callable[..., TestClient]]:
    """``make_client(backends=None, **settings)``: a started app with the given settings;
    a :class:`DetectorControl` behind the backends is armed once start-up is done."""
    opened: list[TestClient] = []

    def make(backends=None, raise_server_exceptions: bool = True, **kw) -> TestClient:
        c = TestClient(create_app(settings(**kw), backends), raise_server_exceptions=raise_server_exceptions)
        c.__enter__()
        opened.append(c)
        given = backends.values() if isinstance(backends, dict) else [backends] if backends else []
        for b in given:
            control = getattr(b.detectors.get(), "control", None)
            if control is not None:
                control.armed = True
        return c

    yield make
    for c in opened:
        c.__exit__(None, None, None)


@pytest.fixture
def fake() -> DetectorControl:
    """Scripts the test detector of ``fake.backends()``."""
    return DetectorControl()
