"""Schemathesis against the live 2-worker server: requests generated from the OpenAPI
schema (schema-valid ones and deliberately invalid ones) never get a 5xx answer, and the
server stays healthy.

The fast test sends a few examples per operation; ``-m slow`` runs many more.
"""

from __future__ import annotations

import httpx
import pytest
import schemathesis  # a declared test dependency (brings hypothesis): missing is an error, not a skip
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from .conftest import LiveServer, assert_healthy


def _fuzz(server: LiveServer, max_examples: int) -> dict[str, dict[int, int]]:
    """Run every operation's generated cases; returns ``{operation: {status: count}}``."""
    raw = httpx.get(server.base + "/openapi.json", timeout=30).json()
    schema = schemathesis.openapi.from_dict(raw)
    seen: dict[str, dict[int, int]] = {}
    operations = [r.ok() for r in schema.get_all_operations()]
    assert any(op.path == "/v1/detect" for op in operations)
    for op in operations:
        label = f"{op.method.upper()} {op.path}"
        counts = seen.setdefault(label, {})
        strategy = op.as_strategy(schemathesis.GenerationMode.POSITIVE)
        try:  # invalid requests too (wrong types, out-of-range options, missing parts)
            strategy = strategy | op.as_strategy(schemathesis.GenerationMode.NEGATIVE)
        except Exception:  # noqa: BLE001 - an operation with nothing to negate
            pass

        @settings(max_examples=max_examples, deadline=None, database=None, derandomize=True,
                  suppress_health_check=list(HealthCheck))
        @given(data=st.data())
        def run(data) -> None:
            case = data.draw(strategy)
            response = case.call(base_url=server.base, headers={"connection": "close"}, timeout=120)
            counts[response.status_code] = counts.get(response.status_code, 0) + 1
            assert response.status_code < 500, (
                f"{label}: {response.status_code} {response.text[:300]}\n{case.as_curl_command()}"
            )

        run()
    return seen


def test_generated_requests_get_no_5xx(server, small_jpeg):
    seen = _fuzz(server, max_examples=8)
    assert seen["POST /v1/detect"], seen
    assert_healthy(server, small_jpeg)


@pytest.mark.slow
def test_many_generated_requests_get_no_5xx(server, small_jpeg):
    _fuzz(server, max_examples=150)
    assert_healthy(server, small_jpeg)
