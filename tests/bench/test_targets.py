"""The benchmark's port picking: distinct ports outside the range connections draw from."""

from __future__ import annotations

import socket

from commserver.bench.targets import _ephemeral_low, free_port


def test_free_ports_are_distinct_bindable_and_below_the_ephemeral_range() -> None:
    low = _ephemeral_low()
    ports = [free_port() for _ in range(200)]
    assert len(set(ports)) == len(ports)
    assert all(1024 <= p < low for p in ports)
    with socket.socket() as sock:  # the last one handed out is really free
        sock.bind(("127.0.0.1", ports[-1]))
