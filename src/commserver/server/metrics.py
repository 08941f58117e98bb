"""Prometheus metrics, read from the core's and the server's own counters at scrape time.

A custom collector (prometheus-client's ``Collector``) turns the counters that already
exist into metric families when Prometheus asks, so the hot path pays nothing for
metrics; only the delivery-latency histogram is counted as copies are handed out, and
only while metrics are on.  ``METRICS`` is the one table of names: the README's table
is tested against it.  Every metric of a world's model (its counters, tick, robots,
subscribers, latency) has one series per hosted world, labelled ``world``, under the
same name as before worlds existed; a removed world's series go with it at the next
scrape.  Connections, control ops and errors are the server's (``SERVER_METRICS``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator, Mapping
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
    from commserver.core import Reason
    from commserver.server.host import Host
    from commserver.server.worlds import World

LATENCY_BUCKETS = (0, 1, 2, 5, 10, 20, 50, 100, 1000)  # ticks
CONTENT_TYPE = CONTENT_TYPE_PLAIN_0_0_4
Family = Callable[["Host", str, str], Metric]
MetricKind = type[CounterMetricFamily] | type[GaugeMetricFamily]


# --- per-world families: one series per hosted world, labelled ``world`` --------------
def _per_world(kind: MetricKind, value: Callable[[World], float]) -> Family:
    def family(server: Host, name: str, doc: str) -> Metric:
        metric = kind(name, doc, labels=["world"])
        for world in server.worlds:
            metric.add_metric([world.name], value(world))
        return metric

    return family


def _counter(value: Callable[[World], float]) -> Family:
    return _per_world(CounterMetricFamily, value)


def _gauge(value: Callable[[World], float]) -> Family:
    return _per_world(GaugeMetricFamily, value)


def _by_reason(values: Callable[[World], Mapping[Reason, int]]) -> Family:
    def family(server: Host, name: str, doc: str) -> Metric:
        metric = CounterMetricFamily(name, doc, labels=["world", "reason"])
        for world in server.worlds:
            for reason, count in sorted((str(r), n) for r, n in values(world).items()):
                metric.add_metric([world.name, reason], count)
        return metric

    return family


def _latency(server: Host, name: str, doc: str) -> Metric:
    metric = HistogramMetricFamily(name, doc, labels=["world"])
    for world in server.worlds:
        counts = world.latency or Counter()
        buckets = [
            (str(float(le)), float(sum(n for t, n in counts.items() if t <= le)))
            for le in LATENCY_BUCKETS
        ]
        buckets.append(("+Inf", float(sum(counts.values()))))
        total = float(sum(t * n for t, n in counts.items()))
        metric.add_metric([world.name], buckets, total)
    return metric


# --- server-wide families: connections and ops, before and across worlds --------------
def _labelled(kind: MetricKind, label: str, values: Callable[[Host], dict[str, float]]) -> Family:
    def family(server: Host, name: str, doc: str) -> Metric:
        metric = kind(name, doc, labels=[label])
        for key, value in sorted(values(server).items()):
            metric.add_metric([key], value)
        return metric

    return family


def _server_gauge(value: Callable[[Host], float]) -> Family:
    return lambda s, name, doc: GaugeMetricFamily(name, doc, value=value(s))


def _ops(server: Host, name: str, doc: str) -> Metric:
    metric = CounterMetricFamily(name, doc, labels=["op", "outcome"])
    for (op, outcome), count in sorted(server.op_counts.items()):
        metric.add_metric([op, outcome], count)
    return metric


def _prefixed(prefix: str) -> Callable[[Host], dict[str, float]]:
    def values(server: Host) -> dict[str, float]:
        return {k[len(prefix) :]: n for k, n in server.counters.items() if k.startswith(prefix)}

    return values


# name (without _total: the exposition adds it to counters) -> (family, help text).
# The per-world ones (_counter, _gauge, _by_reason, _latency) carry a ``world`` label;
# WORLD_METRICS names them, for the README's table and its test.
METRICS: dict[str, tuple[Family, str]] = {
    "commserver_messages_accepted": (
        _counter(lambda w: w.core.stats.accepted),
        "messages robots sent",
    ),
    "commserver_messages_fanned_out": (
        _counter(lambda w: w.core.stats.fanned_out),
        "messages past the sender checks",
    ),
    "commserver_messages_rejected": (
        _by_reason(lambda w: w.core.stats.rejected),
        "messages refused at the sender, by reason",
    ),
    "commserver_copies_created": (_counter(lambda w: w.core.stats.created), "receiver copies made"),
    "commserver_copies_delivered": (
        _counter(lambda w: w.core.stats.delivered),
        "copies handed to receivers",
    ),
    "commserver_copies_dropped": (
        _by_reason(lambda w: w.core.stats.dropped),
        "copies dropped, by reason",
    ),
    "commserver_copies_pending": (
        _gauge(lambda w: w.core.stats.pending),
        "copies queued, not yet delivered",
    ),
    "commserver_robots_registered": (
        _gauge(lambda w: len(w.core.list_robots())),
        "robots the model holds",
    ),
    "commserver_robots_connected": (
        _gauge(lambda w: len(w.robots)),
        "robots with an open connection",
    ),
    "commserver_tick": (_gauge(lambda w: w.core.tick), "the current tick"),
    "commserver_ticks_per_second": (
        _gauge(lambda w: w.events.tick_rate()),
        "ticks per second over the last 5 s",
    ),
    "commserver_outbox_bytes": (
        _server_gauge(lambda s: sum(x.outbox.queued_bytes for x in s.sessions)),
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
        _gauge(lambda w: len(w.events.subscribers)),
        "live event subscribers",
    ),
    "commserver_event_subscribers_dropped": (
        _counter(lambda w: w.events.dropped_subscribers),
        "subscribers dropped for not reading",
    ),
    "commserver_delivery_latency_ticks": (
        _latency,
        "ticks from send to delivery of each delivered copy",
    ),
}
SERVER_METRICS = frozenset(  # server-wide: a connection or an op may precede any world
    {
        "commserver_outbox_bytes",
        "commserver_connections_open",
        "commserver_control_ops",
        "commserver_errors",
    }
)
WORLD_METRICS = frozenset(METRICS) - SERVER_METRICS  # one series per world, label ``world``


class CoreCollector(Collector):
    """Every metric of ``METRICS``, computed from the live counters at each scrape."""

    def __init__(self, server: Host) -> None:
        self.server = server

    def collect(self) -> Iterator[Metric]:
        """Called by the registry on each scrape (on the event loop's thread)."""
        for name, (family, doc) in METRICS.items():
            yield family(self.server, name, doc)


def registry_for(server: Host) -> CollectorRegistry:
    """A registry of its own (not the process-global one) holding the server's collector."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(CoreCollector(server))
    return registry


def render(registry: CollectorRegistry) -> bytes:
    """The text exposition format of one scrape."""
    return generate_latest(registry)
