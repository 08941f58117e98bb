"""Prometheus metrics, read from the core's and the server's own counters at scrape time.

A custom collector (prometheus-client's ``Collector``) turns the counters that already
exist into metric families when Prometheus asks, so the hot path pays nothing for
metrics; only the delivery-latency histogram is counted as copies are handed out, and
only while metrics are on.  ``METRICS`` is the one table of names: the README's table
is tested against it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from prometheus_client.core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    HistogramMetricFamily,
    Metric,
)
from prometheus_client.exposition import CONTENT_TYPE_PLAIN_0_0_4, generate_latest
from prometheus_client.registry import Collector, CollectorRegistry

if TYPE_CHECKING:
    from commserver.server.app import CommServer

LATENCY_BUCKETS = (0, 1, 2, 5, 10, 20, 50, 100, 1000)  # ticks
CONTENT_TYPE = CONTENT_TYPE_PLAIN_0_0_4
Family = Callable[["CommServer", str, str], Metric]


def _counter(value: Callable[[CommServer], float]) -> Family:
    return lambda s, name, doc: CounterMetricFamily(name, doc, value=value(s))


def _gauge(value: Callable[[CommServer], float]) -> Family:
    return lambda s, name, doc: GaugeMetricFamily(name, doc, value=value(s))


def _labelled(
    kind: type[CounterMetricFamily] | type[GaugeMetricFamily],
    label: str,
    values: Callable[[CommServer], dict[str, float]],
) -> Family:
    def family(server: CommServer, name: str, doc: str) -> Metric:
        metric = kind(name, doc, labels=[label])
        for key, value in sorted(values(server).items()):
            metric.add_metric([key], value)
        return metric

    return family


def _ops(server: CommServer, name: str, doc: str) -> Metric:
    metric = CounterMetricFamily(name, doc, labels=["op", "outcome"])
    for (op, outcome), count in sorted(server.op_counts.items()):
        metric.add_metric([op, outcome], count)
    return metric


def _latency(server: CommServer, name: str, doc: str) -> Metric:
    counts = server.latency or Counter()
    buckets = [
        (str(float(le)), float(sum(n for t, n in counts.items() if t <= le)))
        for le in LATENCY_BUCKETS
    ]
    buckets.append(("+Inf", float(sum(counts.values()))))
    total = float(sum(t * n for t, n in counts.items()))
    return HistogramMetricFamily(name, doc, buckets=buckets, sum_value=total)


def _prefixed(prefix: str) -> Callable[[CommServer], dict[str, float]]:
    def values(server: CommServer) -> dict[str, float]:
        return {k[len(prefix) :]: n for k, n in server.counters.items() if k.startswith(prefix)}

    return values


# name (without _total: the exposition adds it to counters) -> (family, help text)
METRICS: dict[str, tuple[Family, str]] = {
    "commserver_messages_accepted": (
        _counter(lambda s: s.core.stats.accepted),
        "messages robots sent",
    ),
    "commserver_messages_fanned_out": (
        _counter(lambda s: s.core.stats.fanned_out),
        "messages past the sender checks",
    ),
    "commserver_messages_rejected": (
        _labelled(
            CounterMetricFamily,
            "reason",
            lambda s: {str(r): n for r, n in s.core.stats.rejected.items()},
        ),
        "messages refused at the sender, by reason",
    ),
    "commserver_copies_created": (_counter(lambda s: s.core.stats.created), "receiver copies made"),
    "commserver_copies_delivered": (
        _counter(lambda s: s.core.stats.delivered),
        "copies handed to receivers",
    ),
    "commserver_copies_dropped": (
        _labelled(
            CounterMetricFamily,
            "reason",
            lambda s: {str(r): n for r, n in s.core.stats.dropped.items()},
        ),
        "copies dropped, by reason",
    ),
    "commserver_copies_pending": (
        _gauge(lambda s: s.core.stats.pending),
        "copies queued, not yet delivered",
    ),
    "commserver_robots_registered": (
        _gauge(lambda s: len(s.core.list_robots())),
        "robots the model holds",
    ),
    "commserver_robots_connected": (
        _gauge(lambda s: len(s.robots)),
        "robots with an open connection",
    ),
    "commserver_tick": (_gauge(lambda s: s.core.tick), "the current tick"),
    "commserver_ticks_per_second": (
        _gauge(lambda s: s.events.tick_rate()),
        "ticks per second over the last 5 s",
    ),
    "commserver_outbox_bytes": (
        _gauge(lambda s: sum(x.outbox.queued_bytes for x in s.sessions)),
        "bytes waiting to be written to all connections",
    ),
    "commserver_connections_open": (
        _labelled(
            GaugeMetricFamily, "endpoint", lambda s: dict(Counter(x.endpoint for x in s.sessions))
        ),
        "open connections, by endpoint",
    ),
    "commserver_control_ops": (_ops, "control ops run, by op and outcome (ok or error code)"),
    "commserver_errors": (
        _labelled(CounterMetricFamily, "code", _prefixed("errors.")),
        "errors sent to peers, by code",
    ),
    "commserver_event_subscribers": (
        _gauge(lambda s: len(s.events.subscribers)),
        "live event subscribers",
    ),
    "commserver_event_subscribers_dropped": (
        _counter(lambda s: s.events.dropped_subscribers),
        "subscribers dropped for not reading",
    ),
    "commserver_delivery_latency_ticks": (
        _latency,
        "ticks from send to delivery of each delivered copy",
    ),
}


class CoreCollector(Collector):
    """Every metric of ``METRICS``, computed from the live counters at each scrape."""

    def __init__(self, server: CommServer) -> None:
        self.server = server

    def collect(self) -> Iterator[Metric]:
        """Called by the registry on each scrape (on the event loop's thread)."""
        for name, (family, doc) in METRICS.items():
            yield family(self.server, name, doc)


def registry_for(server: CommServer) -> CollectorRegistry:
    """A registry of its own (not the process-global one) holding the server's collector."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(CoreCollector(server))
    return registry


def render(registry: CollectorRegistry) -> bytes:
    """The text exposition format of one scrape."""
    return generate_latest(registry)
