"""The control-panel endpoint: requests naming an op, answered by responses."""

from __future__ import annotations

from typing import Any

import structlog

from commserver.exceptions import CommServerError
from commserver.protocol import control as frames
from commserver.protocol.ops import OPS, run_op
from commserver.server.connection import Session

log = structlog.get_logger("commserver")


class ControlSession(Session):
    """One control panel's connection (several may be connected)."""

    endpoint = "control"
    client_frames = frames.CLIENT_FRAMES

    async def on_hello(self, frame: Any) -> None:
        """Accept the panel if its token is right."""
        self.check_token(self.config.control_token, frame.token)
        self.send({"type": "welcome", "tick": self.server.core.tick})

    def on_frame(self, frame: Any) -> None:
        """Run one op and answer with the same id."""
        assert isinstance(frame, frames.Request)
        try:
            result = self._run(frame.op, frame.args)
        except CommServerError as exc:
            log.warning("control_refused", op=frame.op, code=exc.code, error=exc.message)
            self.send(
                {
                    "type": "response",
                    "id": frame.id,
                    "ok": False,
                    "error": {"code": exc.code, "message": exc.message},
                }
            )
            return
        if not OPS[frame.op].read_only:
            log.info("control_op", op=frame.op, args=frame.args)
        self.send({"type": "response", "id": frame.id, "ok": True, "result": result})

    def _run(self, op: str, args: dict[str, Any]) -> object:
        result = run_op(self.server.core, op, args)
        if op == "stats":
            assert isinstance(result, dict)
            result["server"] = self.server.server_stats()
        elif op == "remove_robot":
            self.server.kick_robot(args["name"], "removed", "the control panel removed this robot")
        return result
