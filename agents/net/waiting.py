"""Waiting for a condition on an agent's or a coordinator's state, without polling.

The state lives in plain attributes that the bus handlers change; each handler calls
``Changes.notify()`` after it changed something, and a task that needs a condition awaits
``Changes.wait_for(predicate, timeout_s)``. The predicate is tested at once and then after every
notification, never on a timer: whatever a predicate reads must be changed by a notifying handler
(a condition that depends on the time needs a ``timeout_s``).

All of it runs on one event loop: handlers are loop callbacks (``agents.net.bus`` delivers Zenoh
samples with ``call_soon_threadsafe``), so a notification cannot slip in between a waiter's test
of the predicate and its sleep.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

__all__ = ["Changes"]


class Changes:
    """Notified when the state changes; ``await changes.wait_for(lambda: ...)`` until it holds.

    Every waiter sleeps on the current ``asyncio.Event``; ``notify`` sets it and starts a fresh
    one, so any number of tasks may wait at once and none of them misses (or swallows) a change.
    """

    def __init__(self) -> None:
        self._event = asyncio.Event()

    def notify(self) -> None:
        """Wake every waiter to test its predicate again (safe from any loop callback)."""
        self._event.set()
        self._event = asyncio.Event()

    async def wait_for(self, predicate: Callable[[], bool], timeout_s: float | None = None) -> None:
        """Return once predicate() holds (at once, without yielding, if it already does).

        Raises TimeoutError after timeout_s seconds of the loop's clock (None: no limit); a
        cancellation goes through untouched (``asyncio.timeout``, unlike ``wait_for``, never
        turns it into a timeout).
        """
        async with asyncio.timeout(timeout_s):
            while not predicate():
                await self._event.wait()
