"""The demo page and the offline API docs in a real headless browser (Debian's Chromium,
driven by Playwright), against a real server process.

Skips when Chromium or Playwright is missing, unless ``DIGITAL_EYE_REQUIRE_BROWSER=1``
(CI sets it), when it fails instead. With ``DIGITAL_EYE_SCREENSHOT=PATH`` it saves the
page with its answer (a JPEG for a ``.jpg`` path, else a PNG; ``scripts/demo_screenshot.sh``
makes ``docs/figures/demo_page.jpg`` so).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path
from typing import Any, Iterator
from urllib.parse import urlsplit

import httpx
import pytest

from tests.serving import free_port, model_dir, server_process, wait_ready

REQUIRED = os.environ.get("DIGITAL_EYE_REQUIRE_BROWSER") == "1"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
API_KEY = "demo-test-key"
WAIT_MS = 60_000
"""Longest wait for a condition on the page (a hang guard: every wait is on a condition)."""
START_WAIT_S = 300.0
REPO = Path(__file__).resolve().parents[2]


def _browser_or_skip() -> Any:
    """Playwright's sync API, or a skip (a failure under ``DIGITAL_EYE_REQUIRE_BROWSER=1``)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        reason = "the browser test needs playwright (pip install -e '.[test]')"
    else:
        if CHROMIUM:
            return sync_playwright
        reason = "the browser test needs Chromium (apt-get install chromium)"
    if REQUIRED:
        pytest.fail(f"DIGITAL_EYE_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser_api() -> Any:
    """Playwright's ``sync_playwright``, checked before any server starts."""
    return _browser_or_skip()


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Iterator[str]:
    """The service as a real uvicorn process with an API key, on a free local port."""
    tmp = tmp_path_factory.mktemp("browser")
    port = free_port()
    env = {**os.environ, "DIGITAL_EYE_API_KEY": API_KEY, "DIGITAL_EYE_LOG_LEVEL": "warning",
           "DIGITAL_EYE_REQUEST_TIMEOUT_S": "120"}
    env.pop("DIGITAL_EYE_API_KEYS", None)
    env.pop("PROMETHEUS_MULTIPROC_DIR", None)
    cmd = [sys.executable, "-m", "service", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--workers", "1", "--model", str(model_dir(tmp))]
    base = f"http://127.0.0.1:{port}"
    with server_process(cmd, env, tmp / "server.log", REPO) as proc:
        wait_ready(base, proc, tmp / "server.log", START_WAIT_S)
        yield base


@pytest.fixture(scope="module")
def page(browser_api: Any, server: str) -> Iterator[Any]:
    """A Chromium page that may reach only the server: every other request is aborted and
    recorded in ``page.outside``."""
    host = urlsplit(server).netloc
    with browser_api() as p:
        # a made-up camera (Chromium's test pattern), allowed without asking
        fake_camera = ["--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream"]
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=fake_camera)
        context = browser.new_context(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
        pg = context.new_page()
        pg.outside = []

        def only_the_server(route: Any) -> None:
            url = route.request.url
            if urlsplit(url).scheme in ("http", "https") and urlsplit(url).netloc != host:
                pg.outside.append(url)
                route.abort()
            else:
                route.continue_()

        context.route("**/*", only_the_server)
        pg.set_default_timeout(WAIT_MS)
        try:
            yield pg
        finally:
            browser.close()


@pytest.fixture(scope="module")
def grace_hopper() -> Path:
    """A real photo of a face from a test dependency (matplotlib's sample data)."""
    from matplotlib import cbook

    return Path(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False))


def _detect(server: str, photo: Path, **params: str) -> dict:
    r = httpx.post(server + "/v1/detect", params=params, headers={"X-API-Key": API_KEY},
                   files={"image": (photo.name, photo.read_bytes(), "image/jpeg")}, timeout=120)
    assert r.status_code == 200, r.text
    return r.json()


def _pixel(page: Any, canvas: str, x: float, y: float) -> list[int]:
    return page.evaluate(
        "([sel, x, y]) => Array.from(document.querySelector(sel).getContext('2d')"
        ".getImageData(Math.round(x), Math.round(y), 1, 1).data)",
        [canvas, x, y],
    )


def test_demo_page_needs_the_key_then_draws_the_search(page: Any, server: str, grace_hopper: Path) -> None:
    page.goto(server + "/")
    error = page.locator("#error")
    error.wait_for(state="visible")
    assert "401 unauthorized" in error.inner_text()  # the server's JSON error, readable

    page.fill("#api-key", API_KEY)
    page.dispatch_event("#api-key", "change")
    error.wait_for(state="hidden")
    info = httpx.get(server + "/v1/info", headers={"X-API-Key": API_KEY}).json()
    page.wait_for_selector("#detector option:not([disabled])", state="attached")
    served = page.eval_on_selector_all("#detector option:not([disabled])", "os => os.map(o => o.value)")
    assert served == list(info["detectors"])
    assert page.input_value("#detector") == info["default_detector"]

    page.set_input_files("#file-input", str(grace_hopper))
    page.wait_for_selector("#eye-panel[data-state=done]")
    page.wait_for_selector("#full-panel[data-state=done]")

    eye = _detect(server, grace_hopper, method="mipomdp", policy="kernel", trace="true")
    full = _detect(server, grace_hopper, method="full")
    assert page.inner_text("#eye-n-fixations") == str(eye["n_fixations"])
    assert page.locator("#eye-trace tbody tr").count() == len(eye["fixations"])
    shown = page.evaluate("window.digitalEye.eye")
    assert all(len(f["belief"]) == info["grid"]["size"] for f in shown["fixations"])  # the heat maps
    drawn = page.evaluate("window.digitalEye.drawn")
    assert drawn["fixations"] == len(eye["fixations"])
    assert drawn["heat"] > 0  # the last belief, as cells tinted over the photo
    assert len(drawn["faces"]) == len(eye["faces"])
    for text in (page.inner_text("#eye-timings"), page.inner_text("#full-timings")):
        assert "decode" in text and "search" in text and "round trip" in text
    assert page.inner_text("#full-face") != "–" and page.inner_text("#comparison")
    assert ("no face" in page.inner_text("#full-face")) == (not full["faces"])
    if eye["faces"]:
        box = drawn["faces"][0]
        r, g, b, _ = _pixel(page, "#eye-canvas", box["x"] + box["w"] / 2, box["y"] + box["h"])
        assert (r, g, b) == (0, 230, 118)  # the face box's bottom edge, in the face colour
        assert "probability" in page.inner_text("#eye-face")

    screenshot = os.environ.get("DIGITAL_EYE_SCREENSHOT")
    if screenshot:
        # a .jpg path saves a JPEG (a fifth of the PNG's bytes for this photo-heavy page)
        jpeg = screenshot.lower().endswith((".jpg", ".jpeg"))
        page.screenshot(path=str(REPO / screenshot), full_page=True, **({"quality": 75} if jpeg else {}))
    assert page.outside == []


def test_a_refused_upload_shows_the_servers_error(page: Any, server: str, tmp_path: Path) -> None:
    page.goto(server + "/")
    page.fill("#api-key", API_KEY)
    page.dispatch_event("#api-key", "change")
    page.wait_for_selector("#detector option", state="attached")
    text_file = tmp_path / "notes.txt"
    text_file.write_text("not an image")
    page.set_input_files("#file-input", str(text_file))
    page.wait_for_selector("#eye-panel[data-state=error]")
    assert "415 unsupported_media_type" in page.inner_text("#error")


def test_a_camera_snapshot_is_searched(page: Any, server: str) -> None:
    page.goto(server + "/")
    page.fill("#api-key", API_KEY)
    page.dispatch_event("#api-key", "change")
    page.wait_for_selector("#detector option", state="attached")
    page.click("#camera-start")
    page.wait_for_selector("#camera-box[data-state=live]")
    page.click("#camera-snap")
    page.wait_for_selector("#eye-panel[data-state=done]")
    page.wait_for_selector("#full-panel[data-state=done]")
    shown = page.evaluate("window.digitalEye.eye")
    assert shown["image"]["format"] == "JPEG" and shown["image"]["width"] > 0
    assert page.inner_text("#eye-n-fixations") == str(shown["n_fixations"])
    assert page.outside == []


def test_swagger_ui_and_redoc_render_offline(page: Any, server: str) -> None:
    page.goto(server + "/docs")
    page.wait_for_selector(".swagger-ui .info .title")
    assert "digital-eye" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".swagger-ui .opblock-summary-path[data-path='/v1/detect']")
    page.goto(server + "/redoc")
    page.wait_for_selector("redoc h1")
    assert "digital-eye" in page.inner_text("redoc h1")
    assert page.outside == []
