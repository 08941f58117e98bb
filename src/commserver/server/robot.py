"""The robot endpoint's session: a ``RobotConnection`` on a socket, and its deliveries.

The thesis's SendHandler (this connection's reader) feeds the core through the
connection (protocol/endpoints.py); its ReceiveHandler (the writer task) drains this
robot's outbox, which the world fills (``World.deliver``).
"""

from __future__ import annotations

import asyncio

from commserver.protocol.connection import Attach, Deliver
from commserver.protocol.endpoints import RobotConnection
from commserver.server.connection import Session


class RobotSession(Session):
    """One robot's connection, as its world delivers to it (``worlds.RobotPeer``)."""

    endpoint = "robot"
    protocol = RobotConnection
    conn: RobotConnection

    name: str | None = None  # set once the hello registered it
    step_markers = False
    radio_metadata = False
    # The slow-consumer grace of the current episode (armed when the outbox first
    # refuses a copy); cancelled when it drains, so no earlier episode's timer fires.
    slow_timer: asyncio.TimerHandle | None = None
    slow_episode = False  # the outbox refused a copy and has not drained since

    def _attach(self, request: Attach) -> bool:
        """The registered robot's place in its world: deliveries come here now."""
        assert request.name is not None
        conn, world = self.conn, self.world
        self.name, self.step_markers = request.name, conn.step_markers
        self.radio_metadata = conn.radio_metadata
        world.robots[request.name] = self
        if world.events is not None:
            world.events.robot(request.name, connected=True)
        return True

    def _deliver(self, request: Deliver) -> int:
        if request.soon:  # a read's sends: the world's round for this turn takes them
            self.world.deliver_soon(request.names)
            return 0
        return self.world.deliver(request.names)

    def on_space(self) -> None:
        """The outbox drained: hand out copies that were waiting for room."""
        self._end_slow_episode()
        if self.name is not None and not self.closing and self.world.robots.get(self.name) is self:
            self.world.deliver([self.name])

    def _end_slow_episode(self) -> None:
        self.slow_episode = False
        if self.slow_timer is not None:
            self.slow_timer.cancel()
            self.slow_timer = None

    def on_close(self) -> None:
        """Mark the robot disconnected; its record and queue stay for a resume."""
        self._end_slow_episode()
        if self.name is not None and self.world.robots.get(self.name) is self:
            del self.world.robots[self.name]
            if self.world.events is not None:
                self.world.events.robot(self.name, connected=False)
            if self.world.core.is_robot_exist(self.name):
                self.world.core.disconnect(self.name)


RobotSession.performers = {
    **Session.performers,
    Attach: RobotSession._attach,
    Deliver: RobotSession._deliver,
}
