"""commserver on Ray (extra ``ray``): world-host actors, one per core, each one server
holding many worlds.

::

    import ray
    from commserver.ray import start_hosts, create_world, find_world

    ray.init()
    start_hosts()                          # one host per CPU, detached, restarted on failure
    ends = create_world("env-0", seed=7)   # any job: find_world("env-0") gives the same ends
    # RobotClient("r1", host=ends.host, port=ends.robot, world=ends.world) ...

Absolute imports only: this package is named ``commserver.ray`` and must import the real
``ray`` package, never itself.
"""

from commserver.ray.cluster import (
    create_world,
    create_world_near,
    find_world,
    hosts,
    list_worlds,
    remove_world,
    start_host,
    start_hosts,
)
from commserver.ray.host import HOST_PREFIX, NAMESPACE, WorldHost, WorldHostActor
from commserver.ray.worlds import Endpoints, WorldLostError, Worlds
from commserver.server.worlds import UnknownWorldError, WorldExistsError

__all__ = [
    "HOST_PREFIX",
    "NAMESPACE",
    "Endpoints",
    "UnknownWorldError",
    "WorldExistsError",
    "WorldHost",
    "WorldHostActor",
    "WorldLostError",
    "Worlds",
    "create_world",
    "create_world_near",
    "find_world",
    "hosts",
    "list_worlds",
    "remove_world",
    "start_host",
    "start_hosts",
]
