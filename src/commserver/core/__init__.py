"""The communication model, sans I/O: no asyncio, sockets, clocks or global random.

``CommSystem`` takes calls (register, send, advance, control operations) and returns
what happened; the TCP layer only translates frames into these calls.
"""

from commserver.core.system import CommSystem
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
