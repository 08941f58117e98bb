"""Async clients for the three endpoints; failures raise ServerReplyError with its code."""

from commserver.client.control_client import ControlClient
from commserver.client.environment import EnvironmentClient
from commserver.client.robot import RobotClient
from commserver.exceptions import ServerReplyError

__all__ = ["ControlClient", "EnvironmentClient", "RobotClient", "ServerReplyError"]
