"""Real traced runs over TCP, shared by the trace tests: every radio model on, robots
resuming mid-run, control ops, obstructions; every wait is on an ack or a marker."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from commserver.protocol import trace as fmt
from tests.server.harness import running

RADIO_OPS: list[tuple[str, dict[str, Any]]] = [
    ("set_delivery_prob", {"prob": 90}),
    ("set_ramp", {"params": {"full_range": 20, "zero_range": 60}}),
    ("set_path_loss", {"params": {"kind": "log_distance", "shadowing_sigma_db": 4}}),
    ("set_pair_path_loss", {"robot1": "a", "robot2": "b", "params": {"coherence_ticks": 3}}),
    ("set_reception", {"params": {"kind": "logistic", "midpoint_dbm": -70}}),
    ("set_link_reception", {"sender": "c", "receiver": "d", "params": {"kind": "ber_qpsk"}}),
    ("set_burst_loss", {"params": {"p": 0.1, "r": 0.3}}),
    ("set_duplication", {"params": {"prob": 0.4}}),
    ("set_propagation", {"params": {"speed": 7}}),
    ("set_jitter", {"params": {"amount": 2, "kind": "normal"}}),
    ("set_link_jitter", {"sender": "a", "receiver": "c", "params": {"order": "reorder"}}),
    ("set_reorder", {"params": {"prob": 0.2, "gap": 2}}),
]
MEDIUM_OPS: list[tuple[str, dict[str, Any]]] = [  # the shared medium (issue 11)
    ("set_bandwidth", {"params": {"tx_bits_per_tick": 2000, "overhead_bytes": 28}}),
    ("set_robot_bandwidth", {"name": "b", "params": {"tx_bits_per_tick": 800}}),
    ("set_contention", {"params": {"model": "collision", "capture_margin_db": 6}}),
    ("set_robot_rx_capacity", {"name": "c", "params": {"rx_bits_per_tick": 1600}}),
    ("set_expiry", {"params": {"ttl_ticks": 4}}),
]
NAMES = ("a", "b", "c", "d", "e")


def positions(tick: int) -> dict[str, list[float]]:
    """The robots drift apart: the ramp and path loss see a range of distances."""
    return {n: [float(i * (4 + tick)), float(i * i)] for i, n in enumerate(NAMES)}


async def traced_run(
    path: Path, *, radio: bool = True, medium: bool = True, ticks: int = 12, **config: Any
) -> dict[str, Any]:
    """Run a small mission with ``serve --trace path``; return the final ``stats``."""
    async with running(trace=str(path), **config) as sim:
        for name in NAMES:
            await sim.robot(name)
        panel = sim.panel = await sim.control()
        if radio:
            for op, args in RADIO_OPS + (MEDIUM_OPS if medium else []):
                await panel.request(op, **args)
        await sim.robots["e"].join("team")
        await sim.robots["a"].join("team")
        obstruction = [{"a": "a", "b": "e", "blocked": True, "directed": True}]
        await sim.step(positions=positions(0), obstructions=obstruction)
        for tick in range(1, ticks + 1):
            for i, (name, robot) in enumerate(sim.robots.items()):
                await robot.broadcast({"n": tick, "from": name})
                await robot.send(NAMES[(i + 1) % len(NAMES)], tick)
                if tick % 3 == 0:
                    await robot.multicast("team", "x" * tick)
            if tick == 4:  # d goes away; copies for it wait for its resume
                await sim.disconnected("d")
            if tick == 7:
                await panel.request("set_robot_delivery_prob", robot1="b", robot2="c", prob=40)
            if tick == 8:
                resumed = sim.server_robot("d", step_markers=True)
                await sim.stack.enter_async_context(resumed)
                sim.robots["d"] = resumed
            await sim.step(positions=positions(tick))
        stats: dict[str, Any] = await panel.stats()
    return stats


def load(path: Path) -> list[dict[str, Any]]:
    """Every record of a finished trace."""
    return fmt.decode_records(path.read_bytes())
