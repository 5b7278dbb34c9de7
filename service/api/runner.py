"""CPU work off the event loop: a fixed executor with a cap on work in flight.

Searches are blocking CPU work; on the event loop they would stall every other request,
health probes included (a load balancer then marks the replica down).
"""

from __future__ import annotations

import asyncio
from concurrent.futures import Executor
from typing import Any, Awaitable, Callable, TypeVar

from .errors import ApiError

T = TypeVar("T")


async def within(awaitable: Awaitable[T], timeout_s: float | None) -> T:
    """``await awaitable`` with a deadline (``None``: none); raises ``asyncio.TimeoutError``.

    ``asyncio.timeout`` where Python has it (3.11+): it cancels the awaiting task itself,
    where ``asyncio.wait_for`` wraps the awaitable in a task of its own -- about 30 us
    more per call, paid on every body read and every search (loadtests/README.md,
    "Overhead").
    """
    timeout = getattr(asyncio, "timeout", None)
    if timeout is None:  # Python 3.10
        return await asyncio.wait_for(awaitable, timeout_s)
    async with timeout(timeout_s):
        return await awaitable


class SearchRunner:
    """Runs blocking work on a fixed executor, admitting at most ``max_pending`` at once.

    Admission is counted on the event loop (no lock needed) and released when the
    *thread* finishes, not when the caller gives up, so timed-out work still counts
    until it really stops.

    Parameters
    ----------
    executor : Executor
        The worker's search threads.
    max_pending : int
        Jobs running or queued; more answer 503 ``busy`` at once.
    timeout_s : float
        Longest wait for one job (504 ``timeout``).
    """

    def __init__(self, executor: Executor, max_pending: int, timeout_s: float) -> None:
        self.executor = executor
        self.max_pending = max_pending
        self.timeout_s = timeout_s
        self.pending = 0

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` on the executor; raises ``ApiError`` 503/504 when full / too slow."""
        if self.pending >= self.max_pending:
            raise ApiError(
                503,
                "busy",
                f"{self.pending} searches in flight (limit {self.max_pending}); retry shortly",
                headers={"Retry-After": "1"},
            )
        loop = asyncio.get_running_loop()
        self.pending += 1
        fut = loop.run_in_executor(self.executor, fn, *args)
        fut.add_done_callback(self._release)
        try:
            return await within(asyncio.shield(fut), self.timeout_s)
        except asyncio.TimeoutError:
            raise ApiError(
                504, "timeout", f"the search did not finish within {self.timeout_s:g} s"
            ) from None

    def _release(self, fut: asyncio.Future) -> None:
        self.pending -= 1
        if not fut.cancelled():
            fut.exception()  # retrieved: no "never retrieved" warning after a timeout
