"""Ctrl-C and kill between two iterations, never inside one.

An engine iteration changes the iterates, the step sizes and the counters together (the compiled
kernel in one call, which a signal cannot enter), then records residuals and history. A
KeyboardInterrupt raised between the two would leave a partial result whose counters disagree with
its history. Within ``signals_between_iterations()``, SIGINT and SIGTERM only mark themselves
pending; the yielded ``check()``, called where the state is whole, hands each pending signal to the
handler that was installed before (Python's, which raises KeyboardInterrupt, or
``coordinator.run.interrupts``', which does the same for SIGTERM).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["signals_between_iterations"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def signals_between_iterations() -> Iterator[Callable[[], None]]:
    """Defer SIGINT and SIGTERM to ``check()``; outside the main thread, or for a signal whose
    handler is not a Python function (default or ignored), nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    previous = {s: signal.getsignal(s) for s in _SIGNALS}
    deferred = {s: h for s, h in previous.items() if callable(h)}
    pending: list[int] = []
    for s in deferred:
        signal.signal(s, lambda signum, frame: pending.append(signum))

    def check() -> None:
        while pending:
            signum = pending.pop(0)
            deferred[signum](signum, None)

    try:
        yield check
    except BaseException:  # an error on its way out is not replaced by a pending Ctrl-C
        for s, h in deferred.items():
            signal.signal(s, h)
        raise
    for s, h in deferred.items():
        signal.signal(s, h)
    check()  # a signal that came during the last iteration is not lost
