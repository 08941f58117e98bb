"""``scripts/soak --minutes N``: a realistic mixed load on one server process for N minutes.

Robots connect, send (broadcast, point-to-point, multicast), join and leave groups,
and go again (a ``bye`` or an abrupt close; names come back and resume); an
environment ticks and moves them; a control panel changes links, ranges, pair
parameters and groups, and removes robots while they send.  A probe pair, which
nothing else touches, measures send-to-deliver latency.  Every interval (a minute by
default) a sample: the server's RSS, fds and asyncio tasks, latency percentiles, the
accounting identities, error counters and tracebacks in the server log.
"""
