"""How a server process runs its event loop and learns it should stop.

Shared by ``serve``, ``fleet`` (front and workers), ``watch`` and the bridges, so that
none of them imports the CLI for it.
"""

from __future__ import annotations

import asyncio
import signal
from collections.abc import Callable, Coroutine
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # what ends serve, fleet and watch


def event_loop_runner(kind: str) -> Callable[[Coroutine[Any, Any, None]], None]:
    """``asyncio.run`` or ``uvloop.run`` (the ``loop`` setting); ImportError without uvloop."""
    if kind == "uvloop":
        import uvloop  # type: ignore[import-not-found,unused-ignore]

        return uvloop.run  # type: ignore[no-any-return,unused-ignore]
    return asyncio.run


def stop_on_signals() -> asyncio.Event:
    """An event set by SIGINT or SIGTERM, through the running loop's own handlers (so
    they work even where SIGINT was ignored at start, as in a shell's background job)."""
    stop, loop = asyncio.Event(), asyncio.get_running_loop()
    for signum in STOP_SIGNALS:
        loop.add_signal_handler(signum, stop.set)
    return stop
