"""ControlClient: every control-panel op as a typed method.

``events`` (a subscription's frames) holds at most ``MAX_EVENTS``: a panel that does
not read them as fast as they come loses the oldest, counted in ``events_dropped``
(the newest state is what a live view needs; reading the socket stays unblocked, so
responses to requests are never held up behind unread events).
"""

from __future__ import annotations

import asyncio
import itertools
import ssl
from collections.abc import Coroutine
from typing import Any, cast

from commserver.exceptions import ServerReplyError
from commserver.protocol import control_frames as frames
from commserver.protocol.common import Error

from .base import BaseClient
from .models import ModelMethods

MAX_EVENTS = 10_000  # events waiting to be read, at most


class ControlClient(ModelMethods, BaseClient):
    """A control panel: ``await panel.set_delay(2)``; a failed op raises ServerReplyError.

    Every op is a method; the radio's and the medium's models are ``set_MODEL(params, *,
    robot=, pair=, link=)`` and ``get_MODEL(...)`` (``ModelMethods``, generated from the
    model tables).
    """

    server_frames = frames.SERVER_FRAMES
    endpoint = "control"
    default_port = 7102

    def __init__(
        self,
        host: str | None = None,
        port: int | None = None,
        *,
        token: str | None = None,
        world: str | None = None,
        tls: bool | ssl.SSLContext = False,
        ca_file: str | None = None,
    ) -> None:
        super().__init__(host, port, token=token, world=world, tls=tls, ca_file=ca_file)
        self._ids = itertools.count(1)
        self._pending: dict[int | str, asyncio.Future[Any]] = {}
        self.events: asyncio.Queue[dict[str, Any] | None] = asyncio.Queue(
            MAX_EVENTS
        )  # None: closed
        self.events_dropped = 0  # the oldest events, dropped over MAX_EVENTS

    async def request(self, op: str, **args: Any) -> Any:
        """Run any op by name and return its result."""
        request_id = next(self._ids)
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._pending[request_id] = future
        try:
            await self.send_frame({"type": "request", "id": request_id, "op": op, "args": args})
            return await future
        finally:
            self._pending.pop(request_id, None)

    def route(self, frame: Any) -> None:
        """Responses resolve their request by id; anything else is a reply."""
        # A future may be resolved already (a response and an error frame can arrive in
        # one read, before its awaiting request popped it): only unresolved ones are set.
        if isinstance(frame, frames.Response) and frame.id in self._pending:
            future = self._pending[frame.id]
            if future.done():
                return
            if frame.ok:
                future.set_result(frame.result)
            else:
                assert frame.error is not None
                future.set_exception(ServerReplyError(frame.error.code, frame.error.message))
        elif isinstance(frame, frames.Event):
            self._put_event(frame.event)
        elif isinstance(frame, Error) and self._pending:
            self._fail_pending(ServerReplyError(frame.code, frame.message))
        else:
            super().route(frame)

    def _fail_pending(self, error: ServerReplyError) -> None:
        """Every request still waiting fails with ``error`` (a fatal error ends them all)."""
        for future in self._pending.values():
            if not future.done():
                future.set_exception(error)

    def closed(self, error: ServerReplyError) -> None:
        """Every request in flight fails."""
        super().closed(error)
        self._put_event(None)
        self._fail_pending(error)

    def _put_event(self, event: dict[str, Any] | None) -> None:
        """Queue an event (None: closed); over MAX_EVENTS the oldest goes, counted."""
        if self.events.full():
            self.events.get_nowait()
            self.events_dropped += 1
        self.events.put_nowait(event)

    # --- system --------------------------------------------------------------------
    async def startup_all_links(self) -> dict[str, Any]:
        """Enable the system link."""
        return cast("dict[str, Any]", await self.request("startup_all_links"))

    async def shutdown_all_links(self) -> dict[str, Any]:
        """Disable the system link."""
        return cast("dict[str, Any]", await self.request("shutdown_all_links"))

    async def set_range(self, range: float | None) -> dict[str, Any]:
        """System range; None or -1: not set (a copy's range is the sum of the set ones)."""
        return cast("dict[str, Any]", await self.request("set_range", range=range))

    async def set_delay(self, delay: int) -> dict[str, Any]:
        """System delay in ticks."""
        return cast("dict[str, Any]", await self.request("set_delay", delay=delay))

    async def set_delivery_prob(self, prob: float | None) -> dict[str, Any]:
        """System delivery probability 0-100; None: not set."""
        return cast("dict[str, Any]", await self.request("set_delivery_prob", prob=prob))

    async def get_system(self) -> dict[str, Any]:
        """System parameters and the tick."""
        return cast("dict[str, Any]", await self.request("get_system"))

    # --- robots --------------------------------------------------------------------
    async def startup_send_link(self, name: str) -> dict[str, Any]:
        """Enable a robot's send link."""
        return cast("dict[str, Any]", await self.request("startup_send_link", name=name))

    async def shutdown_send_link(self, name: str) -> dict[str, Any]:
        """Disable a robot's send link."""
        return cast("dict[str, Any]", await self.request("shutdown_send_link", name=name))

    async def startup_receive_link(self, name: str) -> dict[str, Any]:
        """Enable a robot's receive link."""
        return cast("dict[str, Any]", await self.request("startup_receive_link", name=name))

    async def shutdown_receive_link(self, name: str) -> dict[str, Any]:
        """Disable a robot's receive link."""
        return cast("dict[str, Any]", await self.request("shutdown_receive_link", name=name))

    async def enable_broadcast(self, name: str) -> dict[str, Any]:
        """Give a robot broadcast."""
        return cast("dict[str, Any]", await self.request("enable_broadcast", name=name))

    async def disable_broadcast(self, name: str) -> dict[str, Any]:
        """Take broadcast away."""
        return cast("dict[str, Any]", await self.request("disable_broadcast", name=name))

    async def enable_p2p(self, name: str) -> dict[str, Any]:
        """Give a robot point-to-point."""
        return cast("dict[str, Any]", await self.request("enable_p2p", name=name))

    async def disable_p2p(self, name: str) -> dict[str, Any]:
        """Take point-to-point away."""
        return cast("dict[str, Any]", await self.request("disable_p2p", name=name))

    async def enable_multicast(self, name: str) -> dict[str, Any]:
        """Give a robot multicast."""
        return cast("dict[str, Any]", await self.request("enable_multicast", name=name))

    async def disable_multicast(self, name: str) -> dict[str, Any]:
        """Take multicast away."""
        return cast("dict[str, Any]", await self.request("disable_multicast", name=name))

    async def set_robot_range(self, name: str, range: float | None) -> dict[str, Any]:
        """A robot's own range; None or -1: not set (ranges add up)."""
        return cast("dict[str, Any]", await self.request("set_robot_range", name=name, range=range))

    async def get_robot(self, name: str) -> dict[str, Any]:
        """A robot's full record."""
        return cast("dict[str, Any]", await self.request("get_robot", name=name))

    async def is_robot_exist(self, name: str) -> bool:
        """Whether the robot is registered."""
        return cast("bool", await self.request("is_robot_exist", name=name))

    async def list_robots(self) -> list[str]:
        """Every registered robot."""
        return cast("list[str]", await self.request("list_robots"))

    async def remove_robot(self, name: str) -> None:
        """Forget a robot (its connection is closed with ``removed``)."""
        await self.request("remove_robot", name=name)

    # --- pairs ---------------------------------------------------------------------
    async def set_robot_delay(self, robot1: str, robot2: str, delay: int | None) -> dict[str, Any]:
        """Pair delay, both ways; None unsets."""
        return cast(
            "dict[str, Any]",
            await self.request("set_robot_delay", robot1=robot1, robot2=robot2, delay=delay),
        )

    async def get_robot_delay(self, robot1: str, robot2: str) -> int | None:
        """Pair delay (None = unset)."""
        return cast(
            "int | None", await self.request("get_robot_delay", robot1=robot1, robot2=robot2)
        )

    async def set_robot_delivery_prob(
        self, robot1: str, robot2: str, prob: float | None
    ) -> dict[str, Any]:
        """Pair delivery probability, both ways; None unsets."""
        return cast(
            "dict[str, Any]",
            await self.request("set_robot_delivery_prob", robot1=robot1, robot2=robot2, prob=prob),
        )

    async def get_robot_delivery_prob(self, robot1: str, robot2: str) -> float | None:
        """Pair delivery probability (None = unset)."""
        return cast(
            "float | None",
            await self.request("get_robot_delivery_prob", robot1=robot1, robot2=robot2),
        )

    # --- groups and stats ----------------------------------------------------------
    async def list_groups(self) -> dict[str, list[str]]:
        """Every group and its members."""
        return cast("dict[str, list[str]]", await self.request("list_groups"))

    async def add_to_group(self, group: str, name: str) -> bool:
        """Add a member; False if it already was one."""
        return cast("bool", await self.request("add_to_group", group=group, name=name))

    async def remove_from_group(self, group: str, name: str) -> bool:
        """Remove a member; False if it was not one."""
        return cast("bool", await self.request("remove_from_group", group=group, name=name))

    async def stats(self) -> dict[str, Any]:
        """The accounting counters."""
        return cast("dict[str, Any]", await self.request("stats"))

    # --- the event stream ----------------------------------------------------------
    async def subscribe(
        self, detail: bool = False, links: bool = False, positions: bool = True, sample: int = 200
    ) -> dict[str, Any]:
        """Start event frames on this connection (protocol/control.md); see ``next_event``."""
        options = {"detail": detail, "links": links, "positions": positions, "sample": sample}
        return cast("dict[str, Any]", await self.request("subscribe", **options))

    async def unsubscribe(self) -> dict[str, Any]:
        """Stop the event frames."""
        return cast("dict[str, Any]", await self.request("unsubscribe"))

    def next_event(self) -> Coroutine[Any, Any, dict[str, Any]]:
        """The next event of a subscription (await it); raises ServerReplyError once closed.

        Not itself a coroutine function: every one of those on this class is an op.
        """
        return self._next_event()

    async def _next_event(self) -> dict[str, Any]:
        event = await self.events.get()
        if event is None:
            self._put_event(None)  # every later call fails the same way
            raise ServerReplyError("connection_closed", "the server closed the connection")
        return event

    async def list_pairs(self) -> list[dict[str, Any]]:
        """Every pair with a parameter set."""
        return cast("list[dict[str, Any]]", await self.request("list_pairs"))

    async def reset(self, remove_robots: bool = False) -> dict[str, Any]:
        """Parameters, pairs, presets, groups and counters back to defaults; ``removed``
        lists the robots forgotten (all of them with ``remove_robots``)."""
        return cast("dict[str, Any]", await self.request("reset", remove_robots=remove_robots))

    async def get_config(self) -> dict[str, Any]:
        """The seed and every setting the server runs with (tokens only as set or not)."""
        return cast("dict[str, Any]", await self.request("get_config"))

    async def create_world(
        self, name: str, seed: int | None = None, radio: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        """A new isolated world (seed: default the server's; radio: a [radio] table)."""
        answer = await self.request("create_world", name=name, seed=seed, radio=radio)
        return cast("dict[str, Any]", answer)

    async def list_worlds(self) -> list[dict[str, Any]]:
        """Every world the server (or fleet) hosts."""
        return cast("list[dict[str, Any]]", (await self.request("list_worlds"))["worlds"])

    async def remove_world(self, name: str) -> dict[str, Any]:
        """Forget a world; its connections are closed with ``world_removed``."""
        return cast("dict[str, Any]", await self.request("remove_world", name=name))

    async def list_ops(self) -> dict[str, str]:
        """Every op with its arguments and what it does."""
        return cast("dict[str, str]", await self.request("list_ops"))

    # --- radio v2: set_MODEL/get_MODEL (ModelMethods), or by model name here ---
    async def set_radio(self, model: str, params: dict[str, Any], **where: str) -> dict[str, Any]:
        """``set_[robot_|pair_|link_]MODEL``, the scope told by the names given:
        none (system), ``name``, ``robot1``/``robot2`` or ``sender``/``receiver``."""
        op = f"set_{radio_scope(where)}{model}"
        return cast("dict[str, Any]", await self.request(op, **where, params=params))

    async def get_radio(self, model: str, **where: str) -> dict[str, Any]:
        """``get_[robot_|pair_|link_]MODEL``: what is set at that scope (see set_radio)."""
        op = f"get_{radio_scope(where)}{model}"
        return cast("dict[str, Any]", await self.request(op, **where))

    async def get_link_radio(self, sender: str, receiver: str) -> dict[str, Any]:
        """A directed link's effective radio parameters, each with its source scope."""
        result = await self.request("get_link_radio", sender=sender, receiver=receiver)
        return cast("dict[str, Any]", result)

    async def set_link_stats(self, enabled: bool) -> dict[str, Any]:
        """Count attempts, deliveries and drops per directed link (or stop)."""
        return cast("dict[str, Any]", await self.request("set_link_stats", enabled=enabled))

    async def link_stats(self, query: dict[str, Any] | None = None) -> dict[str, Any]:
        """Per-link counters: ``{"sender", "receiver"}``, ``{"robot"}`` or ``{"top": N}``
        (the server's default: the top 20 by drops)."""
        args = {} if query is None else {"query": query}
        return cast("dict[str, Any]", await self.request("link_stats", **args))

    async def get_tx_queue(self, name: str) -> dict[str, Any]:
        """A robot's transmit queue (the medium): depth in messages and bytes, and its
        rate and bounds.  The medium's models go through set_radio/get_radio too."""
        return cast("dict[str, Any]", await self.request("get_tx_queue", name=name))


RADIO_SCOPE_PREFIX = {
    (): "",
    ("name",): "robot_",
    ("robot1", "robot2"): "pair_",
    ("receiver", "sender"): "link_",
}


def radio_scope(where: dict[str, str]) -> str:
    """The op-name prefix for the names a radio op was given (a ValueError otherwise)."""
    prefix = RADIO_SCOPE_PREFIX.get(tuple(sorted(where)))
    if prefix is None:
        raise ValueError(
            "give no names (system), name=, robot1= and robot2=, or sender= and receiver="
        )
    return prefix
