"""The control-panel endpoint: requests naming an op, answered by responses."""

from __future__ import annotations

import inspect
from collections.abc import Awaitable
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
    client_frames = frames.WIRE_FRAMES

    async def on_hello(self, frame: Any) -> None:
        """Accept the panel if its token is right."""
        self.check_token(self.config.control_token, frame.token)
        self.bind_world(frame.world)
        self.send({"type": "welcome", "tick": self.world.core.tick, "endpoint": "control"})

    def on_frame(self, frame: Any) -> Awaitable[None] | None:
        """Run one op and answer with the same id; every request gets a response."""
        assert isinstance(frame, frames.RawRequest)
        try:
            request = frames.check_request(frame)
        except frames.BadRequest as exc:
            self._refuse(exc.request_id, frame.op, exc)
            return None
        try:
            result = self._run(request.op, request.args)
        except CommServerError as exc:
            self._refuse(request.id, request.op, exc)
            return None
        if inspect.isawaitable(result):  # a fleet worker asks its front (world ops)
            return self._answer_later(request, result)
        self._answer(request, result)
        return None

    async def _answer_later(self, request: frames.Request, pending: Awaitable[object]) -> None:
        try:
            result = await pending
        except CommServerError as exc:
            self._refuse(request.id, request.op, exc)
            return
        self._answer(request, result)

    def _answer(self, request: frames.Request, result: object) -> None:
        if not OPS[request.op].read_only:
            log.info("control_op", op=request.op, args=request.args, world=self.world.name)
        self.send({"type": "response", "id": request.id, "ok": True, "result": result})

    def _refuse(self, request_id: int | str | None, op: object, exc: CommServerError) -> None:
        shown = op if isinstance(op, str) and len(op) <= 64 else "?"  # the log stays bounded
        log.warning("control_refused", op=shown, code=exc.code, error=exc.message)
        self.server.counters[f"errors.{exc.code}"] += 1
        error = {"code": exc.code, "message": exc.message}
        self.send({"type": "response", "id": request_id, "ok": False, "error": error})

    def _run(self, op: str, args: dict[str, Any]) -> object:
        spec = OPS.get(op)
        if spec is not None and spec.server:
            return run_op(self.server.host, op, args)
        result = run_op(self.world.core, op, args)
        if op == "stats":
            assert isinstance(result, dict)
            result["server"] = self.server.server_stats()
            result["world"] = self.world.name
        elif op == "get_config":
            assert isinstance(result, dict)
            result.update(self.server.effective_config())
            result.update(world=self.world.name, seed=self.world.seed)  # this world's own
        elif op == "remove_robot":
            self.world.kick_robot(args["name"], "removed", "the control panel removed this robot")
        elif op == "reset":
            assert isinstance(result, dict)
            for name in result["removed"]:
                self.world.kick_robot(name, "removed", "the control panel reset the server")
        return result
