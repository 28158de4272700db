"""The real transport: a :class:`protocols.bus.Bus` on a Zenoh session.

zenoh-python calls back on its own threads and has no asyncio API, so every callback only
copies the payload and hands it to the event loop with ``call_soon_threadsafe``; queries run in
the default executor. Configuration is explicit: endpoints given, multicast scouting off, so a
process talks only to the peers it was told about.
"""

from __future__ import annotations

import asyncio
import collections
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from protocols.bus import Handler, Subscription, TokenHandler
from protocols.errors import TransportError

MODES = ("peer", "client", "router")

log = logging.getLogger("bus")


@dataclass(frozen=True)
class Endpoints:
    """Where a component listens and whom it connects to.

    Attributes
    ----------
    mode : str
        ``peer``, ``client`` or ``router``.
    listen, connect : tuple of str
        Endpoints, e.g. ``tcp/127.0.0.1:7447``.
    connect_timeout_s : float
        How long to try the ``connect`` endpoints before giving up.
    lease_ms : int
        The link lease: a hung peer is noticed after one.
    config_file : str, optional
        A Zenoh JSON5 file (credentials, TLS); the fields above override it.
    """

    mode: str = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    connect_timeout_s: float = 5.0
    lease_ms: int = 3000
    config_file: str | None = None   # a Zenoh JSON5 file (credentials, TLS); flags override it

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"zenoh mode {self.mode!r}: expected one of {', '.join(MODES)}")
        for ep in self.listen + self.connect:
            if "/" not in ep:
                raise ValueError(f"endpoint {ep!r}: expected PROTOCOL/ADDRESS, "
                                 "e.g. tcp/127.0.0.1:7447")


def zenoh_config(ep: Endpoints) -> zenoh.Config:
    """The Zenoh configuration of a fleet component (no multicast scouting).

    Parameters
    ----------
    ep : Endpoints
        Where it listens and connects.

    Returns
    -------
    zenoh.Config
        The configuration.
    """
    conf = zenoh.Config.from_file(ep.config_file) if ep.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(ep.mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(ep.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(ep.connect)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    # A dead peer closes its links at once; a hung one is noticed after one lease (3 s: long
    # enough that a loaded machine never loses a live peer, which would change a result):
    # its liveliness tokens vanish with it. Keep-alives go out four times a lease.
    conf.insert_json5("transport/link/tx/lease", str(int(ep.lease_ms)))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    if ep.connect:
        ms = int(ep.connect_timeout_s * 1000)
        conf.insert_json5("connect/timeout_ms",
                          json.dumps({"router": ms, "peer": ms, "client": ms}))
        conf.insert_json5("connect/exit_on_failure", json.dumps({"router": True, "peer": True,
                                                                 "client": True}))
    return conf


def open_session(ep: Endpoints) -> zenoh.Session:
    """A Zenoh session on the given endpoints.

    Parameters
    ----------
    ep : Endpoints
        Where it listens and connects.

    Returns
    -------
    zenoh.Session
        The open session.

    Raises
    ------
    TransportError
        When the configuration is bad or no session can be opened (an endpoint unreachable
        within its timeout).
    """
    try:
        conf = zenoh_config(ep)
    except Exception as exc:
        raise TransportError(f"bad Zenoh configuration {ep.config_file}: {exc}") from None
    try:
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises ZError with the transport's message
        where = ", ".join(ep.connect or ep.listen) or "no endpoint"
        raise TransportError(f"cannot open a Zenoh session ({ep.mode}, {where}): {exc}") from None


class _Undeclare:
    """A :class:`protocols.bus.Subscription` that undeclares a Zenoh entity once."""

    def __init__(self, entity) -> None:
        self._entity = entity

    def close(self) -> None:
        if self._entity is not None:
            entity, self._entity = self._entity, None
            try:
                entity.undeclare()
            except zenoh.ZError as exc:  # already gone with its session
                log.debug("undeclare %s: %s", type(entity).__name__, exc)


class ZenohBus:
    """A fleet component's Zenoh session as a :class:`protocols.bus.Bus`, used from one
    asyncio event loop.

    Parameters
    ----------
    name : str
        The component's name.
    session : zenoh.Session
        Its open session (closed by :meth:`close`).
    loop : asyncio.AbstractEventLoop, optional
        The loop its handlers run on (the current one when None).
    """

    def __init__(self, name: str, session: zenoh.Session,
                 loop: asyncio.AbstractEventLoop | None = None) -> None:
        self.name = name
        self.session = session
        self.loop = loop or asyncio.get_event_loop()
        self._publishers: dict[str, zenoh.Publisher] = {}
        self.published = 0
        self.closed = False
        self._pending: collections.deque = collections.deque()
        self._scheduled = False

    @classmethod
    def open(cls, name: str, ep: Endpoints) -> ZenohBus:
        """A bus on a new session (:func:`open_session`) and the current event loop.

        Parameters
        ----------
        name : str
            The component's name.
        ep : Endpoints
            Where it listens and connects.

        Returns
        -------
        ZenohBus
            The bus.
        """
        return cls(name, open_session(ep))

    def publish(self, key: str, payload: bytes) -> None:
        """See :meth:`protocols.bus.Bus.publish`; MAVLink is dropped under congestion."""
        if self.closed:
            return
        pub = self._publishers.get(key)
        if pub is None:
            # Telemetry may be dropped under congestion; everything else (the lockstep's
            # commands and acks, plans, states) waits for room rather than vanish.
            drop = key.endswith("/mavlink")
            pub = self._publishers[key] = self.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.DROP if drop
                else zenoh.CongestionControl.BLOCK)
        pub.put(payload)
        self.published += 1

    def _handoff(self, handler: Callable, *args) -> None:
        """Queue a callback for the event loop; wake the loop once per batch, not per sample.

        One ``call_soon_threadsafe`` per sample writes one byte per sample into the loop's
        self-pipe; thousands a second fill it, and then a signal's wake-up byte (SIGTERM) is
        lost with "BlockingIOError" and the process never hears it. The queue is a deque
        (atomic appends); a drain clears the flag before it empties the queue, so a sample
        queued meanwhile is either drained now or schedules the next drain.
        """
        self._pending.append((handler, args))
        if not self._scheduled:
            self._scheduled = True
            try:
                self.loop.call_soon_threadsafe(self._drain)
            except RuntimeError:  # the loop is closed: the process is shutting down
                log.debug("%s: event loop closed, %d samples not delivered", self.name,
                          len(self._pending))

    def _drain(self) -> None:
        self._scheduled = False
        pending = self._pending
        while pending:
            handler, args = pending.popleft()
            try:
                handler(*args)
            except Exception as exc:  # one bad handler must not starve the others
                self.loop.call_exception_handler({"message": "bus handler failed",
                                                  "exception": exc})

    def subscribe(self, key_expr: str, handler: Handler) -> Subscription:
        """See :meth:`protocols.bus.Bus.subscribe`."""
        def on_sample(sample: zenoh.Sample) -> None:
            self._handoff(handler, str(sample.key_expr), sample.payload.to_bytes())
        return _Undeclare(self.session.declare_subscriber(key_expr, on_sample))

    def declare_token(self, key: str) -> Subscription:
        """See :meth:`protocols.bus.Bus.declare_token`."""
        return _Undeclare(self.session.liveliness().declare_token(key))

    def watch_tokens(self, key_expr: str, handler: TokenHandler) -> Subscription:
        """See :meth:`protocols.bus.Bus.watch_tokens`."""
        def on_sample(sample: zenoh.Sample) -> None:
            self._handoff(handler, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
        return _Undeclare(self.session.liveliness().declare_subscriber(
            key_expr, on_sample, history=True))

    def serve(self, key: str, current: Callable[[], bytes | None]) -> Subscription:
        """See :meth:`protocols.bus.Bus.serve`."""
        def on_query(query: zenoh.Query) -> None:
            value = current()
            if value is not None:
                query.reply(key, value)
        return _Undeclare(self.session.declare_queryable(key, on_query))

    async def fetch(self, key: str, timeout: float = 2.0) -> list[bytes]:
        """See :meth:`protocols.bus.Bus.fetch`; the query runs in the loop's executor."""
        def get() -> list[bytes]:
            out = []
            for reply in self.session.get(key, timeout=timeout):
                if reply.ok is not None:
                    out.append(reply.ok.payload.to_bytes())
            return out
        return await self.loop.run_in_executor(None, get)

    def close(self) -> None:
        """See :meth:`protocols.bus.Bus.close`: the session is closed."""
        if self.closed:
            return
        self.closed = True
        try:
            self.session.close()
        except zenoh.ZError as exc:
            log.warning("%s: closing the Zenoh session failed: %s", self.name, exc)
