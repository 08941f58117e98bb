"""Adapters from simulation and learning frameworks to commserver, without asyncio.

``pettingzoo``: a ParallelEnv wrapper whose agents' messages go through commserver
(the ``adapters`` extra).  ``wire``: the blocking connections the adapters use;
``server``: a ``commserver serve`` child process for scripts and tests.
"""
