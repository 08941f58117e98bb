"""The communication model, sans I/O: no asyncio, sockets, clocks or global random.

``CommSystem`` takes calls (register, send, advance, control operations) and returns
what happened; the TCP layer only translates frames into these calls.
"""

from typing import TYPE_CHECKING

from commserver.core.types import (
    ALL_CAPABILITIES,
    BROADCAST_ADDRESS,
    Capability,
    Copy,
    CopyMeta,
    Kind,
    Message,
    Reason,
    SendResult,
)
from commserver.quoting import quote

if TYPE_CHECKING:
    from commserver.core.system import CommSystem


def __getattr__(name: str) -> object:
    # CommSystem is loaded on first use, not with the package: a robot's process needs
    # the types (through the protocol), not the model, its stores and its radio.
    if name == "CommSystem":
        from commserver.core.system import CommSystem

        return CommSystem
    raise AttributeError(f"module {quote(__name__)} has no attribute {quote(name)}")


__all__ = [
    "ALL_CAPABILITIES",
    "BROADCAST_ADDRESS",
    "Capability",
    "CommSystem",
    "Copy",
    "CopyMeta",
    "Kind",
    "Message",
    "Reason",
    "SendResult",
]
