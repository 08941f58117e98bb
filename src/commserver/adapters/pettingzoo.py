"""PettingZoo: a ParallelEnv whose agents talk to each other through commserver.

``CommsWrapper(env, positions=mpe_positions, ports=server.ports)`` wraps any
``ParallelEnv`` whose agents have positions.  Each agent's action may carry a message::

    {"action": <the env's action>, "message": <any msgpack-able value>, "to": "broadcast"}

(``to`` a robot name or ``"broadcast"``, the default; or ``"group"`` instead of ``to``;
a bare action sends nothing).  Every step the wrapper sends the messages, steps the
env, pushes the agents' new positions with one tick, and gives each agent what the
radio delivered to it during that tick::

    {"observation": <the env's observation>, "messages": [{"from", "content",
     "sent_tick", "received_tick"[, "radio"]}, ...]}

Each wrapper has its own world on the server (so many envs share one server or a
fleet), created at the first reset with the wrapper's seed, and made anew by every
``reset(seed=s)`` with seed ``s``: the radio's draws are keyed by the seed, the sender,
its message number and the receiver, never by timing, and the messages of a step are
listed in a fixed order, so one seed gives the same observations on every run.

Blocking sockets, no asyncio: the wrapper is called like any other env.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from pettingzoo.utils.env import ParallelEnv  # type: ignore[import-untyped,unused-ignore]

from commserver.adapters.wire import TIMEOUT, Control, Environment, Robot

Positions = Callable[[Any], Mapping[str, Sequence[float]]]
Op = tuple[str, Mapping[str, Any]]


def mpe_positions(env: Any) -> dict[str, list[float]]:
    """The agents' positions in an MPE (mpe2) environment: ``world.agents[i].state.p_pos``."""
    return {a.name: [float(v) for v in a.state.p_pos] for a in env.unwrapped.world.agents}


def mpe_positions_3d(env: Any) -> dict[str, list[float]]:
    """MPE positions lifted to z = 0 (for a radio profile that wants 3-D)."""
    return {name: [*p, 0.0] for name, p in mpe_positions(env).items()}


def plain(value: Any) -> Any:
    """A message as msgpack can pack it: numpy arrays and scalars become lists and numbers."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


class CommsWrapper(ParallelEnv):  # type: ignore[misc,unused-ignore]
    """A ParallelEnv whose actions may carry messages and whose observations carry what
    commserver delivered (see the module docstring)."""

    def __init__(
        self,
        env: Any,
        positions: Positions,
        *,
        ports: Mapping[str, int],
        host: str = "127.0.0.1",
        seed: int = 0,
        ops: Sequence[Op] = (),
        radio: Mapping[str, Any] | None = None,
        radio_metadata: bool = False,
        world: str | None = None,
        control_token: str | None = None,
        timeout: float = TIMEOUT,
    ) -> None:
        self.env = env
        self.positions = positions
        self.host, self.ports, self.seed = host, dict(ports), seed
        self.ops = list(ops)  # control ops run on the world after each creation
        self.radio = dict(radio) if radio is not None else None  # create_world's [radio] table
        self.radio_metadata = radio_metadata
        self.world = world or f"pettingzoo-{uuid.uuid4().hex[:12]}"
        self.control_token, self.timeout = control_token, timeout
        self.metadata = getattr(env, "metadata", {})
        self.possible_agents = list(env.possible_agents)
        self.agents = list(getattr(env, "agents", self.possible_agents))
        self.tick = 0
        self._robots: dict[str, Robot] = {}
        self._environment: Environment | None = None
        self._panel: Control | None = None
        self._admin: Control | None = None  # on the default world: creates and removes ours

    # --- the ParallelEnv API -------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset the env; a new world when ``seed`` is given (or on the first reset)."""
        if seed is not None or self._environment is None:
            self._open_world(self.seed if seed is None else seed)
        observations, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.agents)
        assert self._environment is not None
        self._environment.update(self.positions(self.env))
        return {a: self._observe(o, []) for a, o in observations.items()}, infos

    def step(self, actions: Mapping[str, Any]) -> tuple[
        dict[str, Any], dict[str, Any], dict[str, bool], dict[str, bool], dict[str, Any]
    ]:  # fmt: skip
        """Send the messages, step the env, tick with its positions, deliver."""
        if self._environment is None:
            raise RuntimeError("call reset() before step()")
        env_actions = {agent: self._send(agent, action) for agent, action in actions.items()}
        self._barrier()
        observations, rewards, terminations, truncations, infos = self.env.step(env_actions)
        self.agents = list(self.env.agents)
        ack = self._environment.tick(self.positions(self.env))
        self.tick = int(ack["tick"])
        inboxes = {name: robot.until_tick(self.tick) for name, robot in self._robots.items()}
        wrapped = {a: self._observe(o, inboxes.get(a, [])) for a, o in observations.items()}
        for agent in wrapped:
            infos.setdefault(agent, {})["commserver"] = {"tick": self.tick}
        return wrapped, rewards, terminations, truncations, infos

    def observation_space(self, agent: str) -> Any:
        """The env's own space: the ``observation`` entry of each wrapped observation."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        """The env's own space: the ``action`` entry (or the bare action)."""
        return self.env.action_space(agent)

    def render(self) -> Any:
        """The env's render."""
        return self.env.render()

    def state(self) -> Any:
        """The env's global state."""
        return self.env.state()

    @property
    def unwrapped(self) -> Any:
        """The innermost env."""
        return self.env.unwrapped

    def close(self) -> None:
        """Remove this wrapper's world from the server and close the env."""
        self._close_world()
        if self._admin is not None:
            self._admin.close()
            self._admin = None
        self.env.close()

    def control(self, op: str, **args: Any) -> Any:
        """Run a control op on this wrapper's world (after the first reset)."""
        if self._panel is None:
            raise RuntimeError("call reset() first: the world is made by the first reset")
        return self._panel.request(op, **args)

    # --- the radio -----------------------------------------------------------------
    def _send(self, agent: str, action: Any) -> Any:
        """Send the message an action carries; the env's part of the action."""
        if not (isinstance(action, Mapping) and "action" in action):
            return action
        message = action.get("message")
        if message is not None:
            robot = self._robots[agent]
            if "group" in action:
                robot.multicast(str(action["group"]), plain(message))
            else:
                robot.send_to(str(action.get("to", "broadcast")), plain(message))
        return action["action"]

    def _barrier(self) -> None:
        """Every message is handled by the server before the tick (a ping per robot,
        all in flight at once)."""
        pings = {name: robot.start_ping() for name, robot in self._robots.items()}
        for name, ping in pings.items():
            self._robots[name].until_pong(ping)

    def _observe(self, observation: Any, deliveries: list[dict[str, Any]]) -> dict[str, Any]:
        # A fixed order, whatever order the frames of different senders reached the server.
        deliveries = sorted(deliveries, key=_order)
        keys: tuple[str, ...] = ("from", "content", "sent_tick", "received_tick", "kind", "to")
        keys += ("radio",) if self.radio_metadata else ()
        messages = [{k: d.get(k) for k in keys} for d in deliveries]
        return {"observation": observation, "messages": messages}

    def _open_world(self, seed: int) -> None:
        """A fresh world of this name and seed, with the robots, environment and panel."""
        self._close_world()
        if self._admin is None:
            self._admin = Control(self.host, self.ports["control"], token=self.control_token,
                                  timeout=self.timeout)  # fmt: skip
        args: dict[str, Any] = {"name": self.world, "seed": seed}
        if self.radio is not None:
            args["radio"] = self.radio
        self._admin.request("create_world", **args)
        world, timeout = self.world, self.timeout
        self._panel = Control(
            self.host, self.ports["control"], world=world, token=self.control_token, timeout=timeout
        )
        for op, op_args in self.ops:
            self._panel.request(op, **op_args)
        self._environment = Environment(
            self.host, self.ports["environment"], world=world, timeout=timeout
        )
        for agent in self.possible_agents:
            self._robots[agent] = Robot(
                self.host,
                self.ports["robot"],
                agent,
                world=world,
                radio_metadata=self.radio_metadata,
                timeout=timeout,
            )

    def _close_world(self) -> None:
        for link in [*self._robots.values(), self._environment, self._panel]:
            if link is not None:
                link.close()
        self._robots, self._environment, self._panel = {}, None, None
        if self._admin is not None and self.world in {
            w["name"] for w in self._admin.request("list_worlds")["worlds"]
        }:
            self._admin.request("remove_world", name=self.world)


def _order(delivery: Mapping[str, Any]) -> tuple[Any, ...]:
    radio = delivery.get("radio") or {}
    return (
        delivery["received_tick"],
        delivery["sent_tick"],
        delivery["from"],
        bool(radio.get("duplicate")),
    )
