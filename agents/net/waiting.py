"""Waiting for a condition on an agent's or a coordinator's state, without polling.

The state lives in plain attributes that the bus handlers change; each handler calls
``Changes.notify()`` after it changed something, and a task that needs a condition awaits
``Changes.wait_for(predicate, timeout_s)``. The predicate is tested at once and then at every
notification (by ``notify`` itself, which wakes the waiter only once it holds), never on a timer: whatever a predicate reads must be changed by a notifying handler
(a condition that depends on the time needs a ``timeout_s``).

All of it runs on one event loop: handlers are loop callbacks (``agents.net.bus`` delivers Zenoh
samples with ``call_soon_threadsafe``), so a notification cannot slip in between a waiter's test
of the predicate and its sleep, and predicates must be cheap and must not raise for state that is
merely incomplete (a raising predicate ends its waiter with that error).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

__all__ = ["Changes"]


class Changes:
    """Notified when the state changes; ``await changes.wait_for(lambda: ...)`` until it holds.

    ``notify`` tests the predicate of every waiter right there, on the loop, and wakes only the
    waiters whose condition now holds: a barrier that waits for five neighbours is woken once, not
    once per message (a wake-up is a task switch, the predicate a few attribute reads).
    """

    def __init__(self) -> None:
        self._waiters: list[tuple[Callable[[], bool], asyncio.Future[None]]] = []

    def notify(self) -> None:
        """Test every waiter's predicate and wake those that hold (safe from any loop callback)."""
        for predicate, future in list(self._waiters):
            if future.done():
                continue
            try:
                if predicate():
                    future.set_result(None)
            except Exception as exc:  # the waiter, not the notifying handler, sees a failing predicate
                future.set_exception(exc)

    async def wait_for(self, predicate: Callable[[], bool], timeout_s: float | None = None) -> None:
        """Return once predicate() holds (at once, without yielding, if it already does).

        Raises TimeoutError after timeout_s seconds of the loop's clock (None: no limit); a
        cancellation goes through untouched (``asyncio.timeout``, unlike ``wait_for``, never
        turns it into a timeout).
        """
        if predicate():
            return
        entry = (predicate, asyncio.get_running_loop().create_future())
        self._waiters.append(entry)
        try:
            async with asyncio.timeout(timeout_s):
                await entry[1]
        finally:
            self._waiters.remove(entry)
