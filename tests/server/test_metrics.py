"""Prometheus metrics: a scrape parsed by prometheus_client's own parser equals ``stats``."""

from __future__ import annotations

import re
from pathlib import Path

import aiohttp
import pytest
from prometheus_client.parser import text_string_to_metric_families

from commserver.client import EnvironmentClient, RobotClient
from commserver.exceptions import ServerReplyError
from commserver.server.metrics import METRICS, SERVER_METRICS, WORLD_METRICS
from tests.server.harness import Sim, running

README = Path(__file__).resolve().parents[2] / "docs" / "panel.md"  # its metrics table


async def scrape(port: int) -> dict[str, dict[tuple[tuple[str, str], ...], float]]:
    """Sample name -> labels -> value, parsed by the official parser."""
    async with (
        aiohttp.ClientSession() as session,
        session.get(f"http://127.0.0.1:{port}/metrics") as response,
    ):
        assert response.status == 200
        assert response.content_type == "text/plain"
        text = await response.text()
    out: dict[str, dict[tuple[tuple[str, str], ...], float]] = {}
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            out.setdefault(sample.name, {})[tuple(sorted(sample.labels.items()))] = sample.value
    return out


async def busy(sim: Sim) -> None:
    """Deliveries, drops by two reasons, a rejection, a delay and a failed op."""
    a, b, _c = await sim.robot("a"), await sim.robot("b"), await sim.robot("c", comm_type=2)
    panel = await sim.control()
    await panel.set_robot_delivery_prob("a", "b", 0)
    await panel.set_delay(2)
    await b.send("c", "hi")  # delivered at tick 2 (the pair a-b is the lossy one)
    await a.broadcast("to b (lost) and c (no broadcast)")
    await a.send("a", "self")  # rejected: self_address
    for _ in range(3):
        await sim.step()
    with pytest.raises(ServerReplyError):  # a failed op, counted by its code
        await panel.get_robot("ghost")
    await panel.stats()


async def test_a_scrape_equals_stats() -> None:
    async with running(metrics_port=0) as sim:
        await busy(sim)
        stats = sim.server.core.snapshot_stats()
        metrics = await scrape(sim.server.ports["metrics"])
    copies, messages = stats["copies"], stats["messages"]
    assert isinstance(copies, dict)
    assert isinstance(messages, dict)

    def one(name: str) -> float:
        return metrics[name][(("world", "default"),)]

    def by(name: str, label: str) -> dict[str, float]:
        return {dict(k)[label]: v for k, v in metrics[name].items()}

    assert one("commserver_messages_accepted_total") == messages["accepted"] == 3
    assert one("commserver_messages_fanned_out_total") == messages["fanned_out"]
    assert by("commserver_messages_rejected_total", "reason") == messages["rejected"]
    assert one("commserver_copies_created_total") == copies["created"]
    assert one("commserver_copies_delivered_total") == copies["delivered"] == 1
    assert one("commserver_copies_pending") == copies["pending"]
    assert (
        by("commserver_copies_dropped_total", "reason")
        == copies["dropped"]
        == {"lost": 1, "no_capability": 1}
    )
    assert (one("commserver_tick"), one("commserver_robots_registered")) == (3, 3)
    assert one("commserver_robots_connected") == stats["connected"]
    assert by("commserver_connections_open", "endpoint") == {
        "robot": 3,
        "environment": 1,
        "control": 1,
    }
    ops = {tuple(dict(k).values()): v for k, v in metrics["commserver_control_ops_total"].items()}
    assert (ops[("get_robot", "unknown_robot")], ops[("set_delay", "ok")]) == (1, 1)
    # One copy delivered, sent at tick 0 with delay 2: latency 2 ticks.
    latency = {
        dict(k)["le"]: v for k, v in metrics["commserver_delivery_latency_ticks_bucket"].items()
    }
    assert (latency["1.0"], latency["2.0"], latency["+Inf"]) == (0, 1, 1)
    assert metrics["commserver_delivery_latency_ticks_sum"][(("world", "default"),)] == 2
    assert by("commserver_messages_rejected_total", "world") == {"default": 1}


async def test_the_http_endpoint_serves_the_same_metrics() -> None:
    async with running(metrics_port=0, http_port=0) as sim:
        await busy(sim)
        on_metrics = await scrape(sim.server.ports["metrics"])
        on_http = await scrape(sim.server.ports["http"])
    del on_metrics["commserver_connections_open"], on_http["commserver_connections_open"]
    on_metrics.pop("commserver_ticks_per_second"), on_http.pop("commserver_ticks_per_second")
    assert on_http == on_metrics


def test_every_metric_is_in_the_readme_table() -> None:
    rows = re.findall(r"^\| `(commserver_[a-z_]+)` \|[^|]*\|([^|]*)\|", README.read_text(), re.M)
    # The table names counters with their _total, as Prometheus shows them.
    assert {d.removesuffix("_total") for d, _labels in rows} == set(METRICS)
    # Its labels column names `world` exactly for the per-world metrics.
    labelled = {d.removesuffix("_total") for d, labels in rows if "`world`" in labels}
    assert labelled == set(WORLD_METRICS)
    assert set(METRICS) >= SERVER_METRICS  # the server-wide ones are real metrics too


def by_world(samples: dict[tuple[tuple[str, str], ...], float]) -> dict[str, float]:
    return {dict(k)["world"]: v for k, v in samples.items()}


async def test_every_world_has_its_own_series_and_a_removed_one_loses_them() -> None:
    async with running(metrics_port=0) as sim:
        await busy(sim)  # the default world: 3 messages, 1 delivered, tick 3
        panel = await sim.control()
        await panel.request("create_world", name="env-3", seed=3)
        port = sim.server.ports
        async with (
            RobotClient("a", port=port["robot"], world="env-3") as a,
            RobotClient("b", port=port["robot"], world="env-3"),
            EnvironmentClient(port=port["environment"], world="env-3") as env,
        ):
            for _ in range(2):
                await a.send("b", "x")
            await a.ping()
            await env.tick(9)
            both = await scrape(port["metrics"])
        await panel.request("remove_world", name="env-3")
        after = await scrape(port["metrics"])
        default_stats = sim.server.core.snapshot_stats()
    accepted = by_world(both["commserver_messages_accepted_total"])
    assert accepted == {"default": 3, "env-3": 2}
    assert by_world(both["commserver_tick"]) == {"default": 3, "env-3": 9}
    assert by_world(both["commserver_robots_connected"]) == {"default": 3, "env-3": 2}
    count = both["commserver_delivery_latency_ticks_count"]
    assert by_world(count) == {"default": 1, "env-3": 2}
    # The server's own metrics carry no world label.
    assert all("world" not in dict(k) for k in both["commserver_connections_open"])
    for name, samples in after.items():  # env-3's series are gone, default's stay
        assert all(dict(k).get("world") != "env-3" for k in samples), name
    assert by_world(after["commserver_messages_accepted_total"]) == {"default": 3}
    assert isinstance(default_stats["messages"], dict)
    assert default_stats["messages"]["accepted"] == 3
