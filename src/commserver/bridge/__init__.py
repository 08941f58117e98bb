"""Unmodified IP and UDP software over the emulated radio (docs/ip-mode.md).

``packets`` and ``plan`` are sans I/O (routing, addresses, safety checks); ``netns``
makes the namespaces and TUN devices; ``ipbridge`` and ``udp`` are the asyncio bridges,
clients of the robot endpoint (one connection per robot); ``cli`` adds ``commserver
net`` and ``commserver bridge``.
"""
