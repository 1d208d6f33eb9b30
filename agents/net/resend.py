"""When a node re-sends an unchanged message: after a first delay, then at doubling intervals up
to a cap, until it has something new to say.

A lost message is recovered by the sender's re-send, since regular Zenoh messages may be dropped
under congestion. A fixed period turns a slow round into a flood (every waiting node re-sends
while the slow ones compute, which slows them further); doubling the wait bounds the re-sends of
one wait to a logarithm of its length.
"""

from __future__ import annotations

from collections.abc import Iterator

__all__ = ["backoff"]


def backoff(first_s: float, cap_s: float) -> Iterator[float]:
    """The waits between re-sends: first_s, doubling, capped at cap_s (never below first_s)."""
    delay, cap = first_s, max(first_s, cap_s)
    while True:
        yield delay
        delay = min(2 * delay, cap)
