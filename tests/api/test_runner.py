"""service.api.runner: the deadline helper every body read and every search awaits under."""

from __future__ import annotations

import asyncio
import sys

import pytest

from service.api.runner import within


def test_within_returns_the_value_and_allows_no_deadline() -> None:
    async def value() -> int:
        await asyncio.sleep(0)
        return 7

    assert asyncio.run(within(value(), 1.0)) == 7
    assert asyncio.run(within(value(), None)) == 7


def test_within_raises_timeout_error_past_the_deadline() -> None:
    async def late() -> None:
        await within(asyncio.sleep(5), 0.01)

    with pytest.raises(asyncio.TimeoutError):
        asyncio.run(late())


@pytest.mark.skipif(sys.version_info < (3, 11), reason="asyncio.timeout is Python 3.11+")
def test_within_runs_in_the_callers_task() -> None:
    """The reason for ``within``: ``asyncio.wait_for`` wraps what it awaits in a task of
    its own on every call (~30 us each); ``within`` awaits it in the caller's task."""

    async def tasks_while_waiting() -> tuple[int, int]:
        seen = []

        async def probe() -> None:
            seen.append(len(asyncio.all_tasks()))

        await within(probe(), 1.0)
        await asyncio.wait_for(probe(), 1.0)
        return seen[0], seen[1]

    mine, wait_for = asyncio.run(tasks_while_waiting())
    assert mine == 1
    assert wait_for == 2
