"""Command-line flags the tests that start ``commserver serve`` or ``fleet`` share."""

from __future__ import annotations

# Every TCP endpoint on a port the OS picks (the HTTP face is set by each test).
EPHEMERAL_PORTS = ["--robot-port", "0", "--environment-port", "0", "--control-port", "0"]
# ... and no HTTP face: its default 7180 is a fixed port.
EPHEMERAL_NO_HTTP = [*EPHEMERAL_PORTS, "--http-port", ""]
