"""Listening on port 0: Zenoh binds a port the kernel picks, reports it, and peers listening
that way still find each other through the hub's gossip (what ``fleet run`` relies on)."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from protocols.errors import TransportError
from protocols.zenoh_bus import Endpoints, listening, open_session

ANY = "tcp/127.0.0.1:0"


def _port(endpoint: str) -> int:
    return int(endpoint.rsplit(":", 1)[1])


def test_a_session_on_port_0_reports_the_port_it_was_given():
    a = open_session(Endpoints(listen=(ANY,), report_listening=True))
    b = open_session(Endpoints(listen=(ANY,), report_listening=True))
    try:
        (ea,), (eb,) = listening(a), listening(b)
        assert ea.startswith("tcp/127.0.0.1:") and eb.startswith("tcp/127.0.0.1:")
        assert _port(ea) > 0 and _port(eb) > 0 and ea != eb
        for ep in (ea, eb):                      # really listening there
            with socket.create_connection(("127.0.0.1", _port(ep)), timeout=2):
                pass
    finally:
        a.close()
        b.close()


def test_without_the_admin_space_the_endpoints_cannot_be_told():
    s = open_session(Endpoints(listen=(ANY,)))
    try:
        with pytest.raises(TransportError, match="report_listening"):
            listening(s, timeout=0.5)
    finally:
        s.close()


def test_peers_on_port_0_mesh_through_the_hub_and_keep_talking_without_it():
    hub = open_session(Endpoints(listen=(ANY,), report_listening=True))
    endpoint = listening(hub)[0]
    a = open_session(Endpoints(listen=(ANY,), connect=(endpoint,)))
    b = open_session(Endpoints(listen=(ANY,), connect=(endpoint,)))
    got: list[bytes] = []
    arrived = threading.Event()

    def on_sample(sample) -> None:
        got.append(sample.payload.to_bytes())
        arrived.set()
    sub = b.declare_subscriber("mesh/test", on_sample)
    try:
        deadline = time.monotonic() + 10
        while str(b.zid()) not in {str(z) for z in a.info.peers_zid()}:   # the gossip
            assert time.monotonic() < deadline, "a never learnt of b"
            time.sleep(0.05)
        hub.close()                     # from now on a reaches b only on its own link
        time.sleep(0.5)
        deadline = time.monotonic() + 10
        while not arrived.is_set() and time.monotonic() < deadline:
            a.put("mesh/test", b"direct")
            arrived.wait(0.2)
        assert got and got[0] == b"direct"
    finally:
        sub.undeclare()
        a.close()
        b.close()
        if not hub.is_closed():
            hub.close()
