"""The message bus a node talks to: a ``Bus`` protocol with a Zenoh and an in-memory implementation.

After httpx's transports: nodes see only ``publish``, ``subscribe``,
``declare_token``, ``watch`` (liveliness) and ``aclose``. ``ZenohBus`` wraps one Zenoh session;
``MemoryBus`` buses attached to one ``MemoryHub`` deliver to each other in-process, so runtime
tests need no network.

Handlers always run on the event loop of the bus's owner. Zenoh callbacks run on a Zenoh thread, so
``ZenohBus`` copies the payload and hands it over in batches with ``call_soon_threadsafe``
(``ZenohSession.post``); it never blocks in a callback (a ``put`` from a callback into a full 256-deep FIFO handler deadlocks Zenoh 1.x) and it
undeclares every subscriber before closing its session (the exit hang).
"""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Callable, Sequence
from typing import Protocol

__all__ = ["Bus", "MessageHandler", "LivenessHandler", "MemoryHub", "MemoryBus", "ZenohSession", "ZenohBus", "zenoh_config",
           "key_matches", "open_zenoh_bus", "DEFAULT_LEASE_MS"]

MessageHandler = Callable[[str, bytes], None]
LivenessHandler = Callable[[str, bool], None]


class Bus(Protocol):
    """What a node needs from the network."""

    def publish(self, key: str, payload: bytes, *, critical: bool = False) -> None:
        """Send payload on key. A ``critical`` message (a control message a node cannot do
        without, e.g. its epoch input) goes ahead of regular traffic and is never dropped for
        congestion; regular messages may be, and their senders re-send."""

    def subscribe(self, key_expr: str, handler: MessageHandler) -> Callable[[], None]:
        """handler(key, payload) for every later sample on key_expr; returns the unsubscriber."""

    def declare_token(self, key: str) -> Callable[[], None]:
        """Declare a liveliness token; returns the function that undeclares it."""

    def watch(self, key_expr: str, handler: LivenessHandler) -> None:
        """handler(key, alive) for tokens present now and every later change."""

    async def aclose(self) -> None: ...


def key_matches(key_expr: str, key: str) -> bool:
    """Zenoh key-expression matching for concrete keys: ``*`` one chunk, ``**`` any number."""

    def match(p: list[str], k: list[str]) -> bool:
        if not p:
            return not k
        if p[0] == "**":
            return any(match(p[1:], k[i:]) for i in range(len(k) + 1))
        return bool(k) and (p[0] == "*" or p[0] == k[0]) and match(p[1:], k[1:])

    return match(key_expr.split("/"), key.split("/"))


# --- in memory ---------------------------------------------------------------------------------


class MemoryHub:
    """The shared medium of a set of ``MemoryBus`` instances on one event loop."""

    def __init__(self) -> None:
        self.subscribers: list[tuple[MemoryBus, str, MessageHandler]] = []
        self.watchers: list[tuple[MemoryBus, str, LivenessHandler]] = []
        self.tokens: dict[str, int] = {}

    def bus(self) -> MemoryBus:
        return MemoryBus(self)

    def _deliver(self, key: str, payload: bytes) -> None:
        loop = asyncio.get_running_loop()
        for _, expr, handler in list(self.subscribers):
            if key_matches(expr, key):
                loop.call_soon(handler, key, payload)

    def _token(self, key: str, alive: bool) -> None:
        self.tokens[key] = self.tokens.get(key, 0) + (1 if alive else -1)
        loop = asyncio.get_running_loop()
        for _, expr, handler in list(self.watchers):
            if key_matches(expr, key):
                loop.call_soon(handler, key, alive)


class MemoryBus:
    """A ``Bus`` on a ``MemoryHub``; delivery is asynchronous (next loop iteration), like Zenoh."""

    def __init__(self, hub: MemoryHub) -> None:
        self.hub = hub
        self._tokens: set[str] = set()
        self.closed = False

    def publish(self, key: str, payload: bytes, *, critical: bool = False) -> None:
        if not self.closed:  # in memory nothing is dropped: critical or not, delivery is the same
            self.hub._deliver(key, bytes(payload))

    def subscribe(self, key_expr: str, handler: MessageHandler) -> Callable[[], None]:
        entry = (self, key_expr, handler)
        self.hub.subscribers.append(entry)

        def unsubscribe() -> None:
            if entry in self.hub.subscribers:
                self.hub.subscribers.remove(entry)

        return unsubscribe

    def declare_token(self, key: str) -> Callable[[], None]:
        self._tokens.add(key)
        self.hub._token(key, True)

        def undeclare() -> None:
            if key in self._tokens:
                self._tokens.discard(key)
                self.hub._token(key, False)

        return undeclare

    def watch(self, key_expr: str, handler: LivenessHandler) -> None:
        self.hub.watchers.append((self, key_expr, handler))
        loop = asyncio.get_running_loop()
        for key, count in self.hub.tokens.items():
            if count > 0 and key_matches(key_expr, key):
                loop.call_soon(handler, key, True)

    async def aclose(self) -> None:
        if self.closed:
            return
        self.closed = True
        for key in list(self._tokens):
            self._tokens.discard(key)
            self.hub._token(key, False)
        self.hub.subscribers = [s for s in self.hub.subscribers if s[0] is not self]
        self.hub.watchers = [w for w in self.hub.watchers if w[0] is not self]


# --- zenoh -------------------------------------------------------------------------------------


DEFAULT_LEASE_MS = 2500  # why this value: see zenoh_config


def zenoh_config(*, mode: str = "client", listen: Sequence[str] = (), connect: Sequence[str] = (),
                 lease_ms: int = DEFAULT_LEASE_MS):
    """A Zenoh config with multicast scouting off and explicit endpoints only.

    Liveness. A link is declared dead when nothing has arrived on it for ``lease`` ms
    (``transport/link/tx/lease``); an idle link carries ``keep_alive`` keep-alives per lease. Two
    bounds pull apart: a hung (SIGSTOPped) node must be noticed within 3 s, and a node that is
    merely starved of CPU must not be declared lost. The detection time is the lease itself
    (measured with an agent process frozen at iteration 10: 2.00 s with a 2 s lease in 3 of 3
    runs; 2.50 s with 2.5 s in 3 of 3 runs beside two CPU hogs on 2 cores; about 9 s with Zenoh's
    default 10 s). A starved node survives a silence of up to lease - lease / keep_alive. Measured
    with two CPU hogs beside 40 synchronous rounds on 2 cores: 200 agents as tasks of one process
    (one shared session) lost none with leases of 0.6, 1, 2 s; 60 agents as one process each lost 2
    with 0.6 s and 7 with 1 s (keep_alive 4), none with 2 s. So the lease is 2.5 s (detection
    2.5 s, 0.5 s short of the bound) and keep_alive 10 (a keep-alive every 250 ms on an idle link),
    which tolerates 2.25 s of silence, against 0.75 s at 1 s / 4 where losses began and 1.5 s at
    the former 2 s / 4. With 2.5 s / 10, beside the hogs, 200 agents as tasks, 200 agents on 4
    worker processes and 60 agents as one process each lost none and all reported; 200 agents as
    one process each (load average about 190) lost none in the 300 s before the run gave up
    waiting for them all to be ready (spawning 200 processes beside the hogs takes longer than
    that on 2 cores).
    Shared memory is off: by default (zenoh 1.10) every session that sends a message above 3 KB
    maps its own 16 MiB SHM pool, which took a 50-vehicle playback (one session per agent, the
    resent iterate histories over 3 KB) from 0.12 to 1.5 GiB; our messages are small and a few.
    """
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false" if mode == "client" else "true")
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    c.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    c.insert_json5("transport/link/tx/keep_alive", "10")
    c.insert_json5("transport/shared_memory/enabled", "false")
    return c


class ZenohSession:
    """One Zenoh session, shared by the buses of the nodes one process hosts.

    Each bus declares its own publishers, subscribers and liveliness tokens on it and undeclares
    them when it closes, so a node's key space and presence stay its own while the process pays for
    one session (its threads, its link to the router) instead of one per node; messages between
    nodes of the same session are delivered by Zenoh locally. Samples are handed to the event
    loop in batches: the first sample of a batch schedules one drain, later ones join it, so a
    burst costs one loop wake-up, not one per sample.
    """

    def __init__(self, config, loop: asyncio.AbstractEventLoop | None = None) -> None:
        import zenoh

        self.zenoh = zenoh
        self.loop = loop or asyncio.get_running_loop()
        self.session = zenoh.open(config)
        self._pending: list[tuple[Callable[..., None], tuple]] = []
        self._lock = threading.Lock()
        self._fanout: dict[str, list[MessageHandler]] = {}  # key expression -> the buses' handlers
        self._subscribers: dict[str, object] = {}
        self.closed = False

    def subscribe(self, key_expr: str, handler: MessageHandler) -> Callable[[], None]:
        """handler(key, payload) for every later sample on key_expr; returns the unsubscriber.

        Buses that subscribe to the same key expression share one Zenoh subscriber, whose samples
        fan out to their handlers on the loop: a sample costs one callback into Python however many
        of the process's nodes listen to it (each callback contends for the GIL with the loop)."""
        handlers = self._fanout.get(key_expr)
        if handlers is None:
            handlers = self._fanout[key_expr] = []

            def on_sample(sample) -> None:
                self.post(_fan_out, handlers, str(sample.key_expr), sample.payload.to_bytes())

            cb = self.zenoh.handlers.Callback(on_sample, indirect=False)
            self._subscribers[key_expr] = self.session.declare_subscriber(key_expr, cb)
        handlers.append(handler)

        def unsubscribe() -> None:
            if handler in handlers:
                handlers.remove(handler)
                if not handlers and not self.closed:
                    del self._fanout[key_expr]
                    self._subscribers.pop(key_expr).undeclare()

        return unsubscribe

    def bus(self) -> ZenohBus:
        """A bus of its own on this session (closing it leaves the session open)."""
        return ZenohBus(session=self)

    def post(self, handler: Callable[..., None], *args: object) -> None:
        """Run handler(*args) on the event loop, in order, with the other samples of its batch."""
        with self._lock:
            self._pending.append((handler, args))
            if len(self._pending) > 1:
                return  # a drain is already scheduled
        try:
            self.loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # the loop has closed: the node is gone, drop the samples
            pass

    def _drain(self) -> None:
        with self._lock:
            batch, self._pending = self._pending, []
        for handler, args in batch:
            try:
                handler(*args)
            except Exception as exc:  # as the loop would report a failing callback, without losing the rest
                self.loop.call_exception_handler({"message": "bus handler failed", "exception": exc})

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            for sub in self._subscribers.values():
                sub.undeclare()
            self.session.close()


def _fan_out(handlers: list[MessageHandler], key: str, payload: bytes) -> None:
    """Every handler gets the sample, whatever the others do: a failing one is reported as the loop
    reports a failing callback (a round message shared by a process's agents must reach them all)."""
    for handler in list(handlers):
        try:
            handler(key, payload)
        except Exception as exc:
            asyncio.get_running_loop().call_exception_handler({"message": "bus handler failed", "exception": exc})


class ZenohBus:
    """A ``Bus`` over a Zenoh session: its own (opened from ``config``, closed by ``aclose``) or a
    shared ``ZenohSession``, on which it declares and, at ``aclose``, undeclares its own entities."""

    def __init__(self, config=None, loop: asyncio.AbstractEventLoop | None = None, *,
                 session: ZenohSession | None = None) -> None:
        self._owns_session = session is None
        self._shared = ZenohSession(config, loop) if session is None else session
        self._zenoh = self._shared.zenoh
        self.session = self._shared.session
        self._unsubscribers: list[Callable[[], None]] = []
        self._watchers: list = []
        self._tokens: list = []
        self._publishers: dict[tuple[str, bool], object] = {}
        self.closed = False

    def publish(self, key: str, payload: bytes, *, critical: bool = False) -> None:
        """Regular messages use Zenoh's defaults (priority DATA, congestion control DROP).

        Critical ones go at priority DATA_HIGH, which has its own transmission queue on every
        link, so a flood of regular messages towards a slow session cannot fill it, and with
        congestion control BLOCK: a full queue delays them, it never drops them. Blocking is safe
        here: ``put`` releases the GIL, and receiving needs nothing but the GIL (``post``)."""
        if self.closed:
            return
        pub = self._publishers.get((key, critical))
        if pub is None:
            z = self._zenoh
            qos = {"priority": z.Priority.DATA_HIGH, "congestion_control": z.CongestionControl.BLOCK} if critical else {}
            pub = self._publishers[(key, critical)] = self.session.declare_publisher(key, **qos)
        pub.put(payload)

    def subscribe(self, key_expr: str, handler: MessageHandler) -> Callable[[], None]:
        unsubscribe = self._shared.subscribe(key_expr, handler)
        self._unsubscribers.append(unsubscribe)
        return unsubscribe

    def declare_token(self, key: str) -> Callable[[], None]:
        token = self.session.liveliness().declare_token(key)
        self._tokens.append(token)
        done = []

        def undeclare() -> None:
            if not done and not self.closed:
                done.append(True)
                self._tokens.remove(token)
                token.undeclare()

        return undeclare

    def watch(self, key_expr: str, handler: LivenessHandler) -> None:
        put, post = self._zenoh.SampleKind.PUT, self._shared.post

        def on_change(sample) -> None:
            post(handler, str(sample.key_expr), sample.kind == put)

        cb = self._zenoh.handlers.Callback(on_change, indirect=False)
        self._watchers.append(self.session.liveliness().declare_subscriber(key_expr, cb, history=True))

    async def aclose(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._shared.closed:  # the session's close has undeclared everything
            return
        for unsubscribe in reversed(self._unsubscribers):
            unsubscribe()
        for watcher in reversed(self._watchers):
            watcher.undeclare()
        for token in self._tokens:
            token.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        if self._owns_session:
            self._shared.close()


async def open_zenoh_bus(make_config: Callable[[], object], *, wait_s: float) -> ZenohBus:
    """A ``ZenohBus``, retrying for up to wait_s while the endpoint is not up yet (a client cannot
    open a session before the router it connects to listens)."""
    import time

    import zenoh

    deadline = time.monotonic() + wait_s
    while True:
        try:
            return ZenohBus(make_config())
        except zenoh.ZError:
            if time.monotonic() >= deadline:
                raise
            await asyncio.sleep(0.5)
