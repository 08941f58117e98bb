"""VMAS: a radio for a vectorised environment, one commserver world per batch index.

A VMAS environment steps B copies of a scenario at once (``num_envs=B``); here copy
``b`` is world ``f"{prefix}-{b}"`` on the server, with its own environment connection,
one robot per agent, and seed ``seed + b``.  Each step the caller hands over the
agents' positions as one ``[B, n_agents, dims]`` array (a CPU torch tensor or a numpy
array: anything ``numpy.asarray`` takes) and each agent's messages (one per batch
index, ``None`` for silence); ``step`` sends them, moves every world's clock on with the
new positions (all B ticks in flight together) and returns what each agent of each copy
received during the tick.  No torch import, no asyncio: the unit tests run it on numpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from commserver.adapters.pettingzoo import plain
from commserver.adapters.wire import TIMEOUT, Control, Environment, Robot

Inboxes = list[dict[str, list[dict[str, Any]]]]  # [batch index][agent] -> deliveries


class VectorRadio:
    """``radio = VectorRadio(4, ["agent_0", "agent_1"], ports=server.ports)``, then each
    step ``inboxes = radio.step(positions, messages)``; ``close()`` removes the worlds."""

    def __init__(
        self,
        batch: int,
        agents: Sequence[str],
        *,
        ports: Mapping[str, int],
        host: str = "127.0.0.1",
        seed: int = 0,
        prefix: str = "vmas",
        ops: Sequence[tuple[str, Mapping[str, Any]]] = (),
        timeout: float = TIMEOUT,
    ) -> None:
        if batch < 1:
            raise ValueError(f"batch must be at least 1, not {batch}")
        self.batch, self.agents = batch, list(agents)
        self.worlds = [f"{prefix}-{b}" for b in range(batch)]
        self._admin = Control(host, ports["control"], timeout=timeout)
        self._environments: list[Environment] = []
        self._robots: list[dict[str, Robot]] = []
        try:
            for b, world in enumerate(self.worlds):
                self._admin.request("create_world", name=world, seed=seed + b)
                panel = Control(host, ports["control"], world=world, timeout=timeout)
                for op, args in ops:
                    panel.request(op, **args)
                panel.close()
                self._environments.append(
                    Environment(host, ports["environment"], world=world, timeout=timeout)
                )
                self._robots.append(
                    {
                        a: Robot(host, ports["robot"], a, world=world, timeout=timeout)
                        for a in agents
                    }
                )
        except BaseException:
            self.close()
            raise

    def step(self, positions: Any, messages: Mapping[str, Sequence[Any]] | None = None) -> Inboxes:
        """Send ``messages[agent][b]`` (broadcast; ``None``: nothing), tick every world with
        ``positions[b, i]`` for agent i, and return each world's deliveries per agent."""
        where = np.asarray(positions, dtype=np.float64)
        if where.shape[:2] != (self.batch, len(self.agents)):
            raise ValueError(
                f"positions must have shape [{self.batch}, {len(self.agents)}, dims], "
                f"not {list(where.shape)}"
            )
        for agent, contents in (messages or {}).items():
            if len(contents) != self.batch:
                raise ValueError(
                    f"messages[{agent!r}] needs {self.batch} entries, not {len(contents)}"
                )
            for b, content in enumerate(contents):
                if content is not None:
                    self._robots[b][agent].send_to("broadcast", plain(content))
        pings = [(r, r.start_ping()) for robots in self._robots for r in robots.values()]
        for robot, ping in pings:
            robot.until_pong(ping)
        for b, env in enumerate(self._environments):
            env.start_tick({a: where[b, i].tolist() for i, a in enumerate(self.agents)})
        ticks = [env.finish_tick()["tick"] for env in self._environments]
        return [
            {a: robot.until_tick(ticks[b]) for a, robot in robots.items()}
            for b, robots in enumerate(self._robots)
        ]

    def close(self) -> None:
        """Close every connection and remove the worlds."""
        for link in [*self._environments, *(r for rs in self._robots for r in rs.values())]:
            link.close()
        self._environments, self._robots = [], []
        hosted = {w["name"] for w in self._admin.request("list_worlds")["worlds"]}
        for world in self.worlds:
            if world in hosted:
                self._admin.request("remove_world", name=world)
        self._admin.close()
