"""ControlClient against a scripted server: frames that arrive together, out of the usual order."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from commserver.client import ControlClient, ServerReplyError
from tests.client.fake import scripted_server

WAIT = 5.0  # seconds: a loopback round trip, generous for a loaded machine


def response_then_error(frame: dict[str, Any]) -> list[dict[str, Any]]:
    """Request 1 gets its response and, in the same write, a fatal error frame."""
    ok = {"type": "response", "id": frame["id"], "ok": True, "result": "done"}
    fatal = {"type": "error", "code": "shutting_down", "message": "the server is shutting down"}
    return [ok, fatal] if frame["id"] == 1 else []


async def test_a_response_and_an_error_in_one_read_resolve_each_request_once() -> None:
    # Item 9.4: the error frame used to call set_exception on request 1's future,
    # already resolved, and the reader died with InvalidStateError.
    async with scripted_server(response_then_error) as port, ControlClient(port=port) as panel:
        # Tasks start in creation order, so the first request gets id 1.
        first = asyncio.ensure_future(panel.request("get_system"))
        second = asyncio.ensure_future(panel.request("stats"))
        assert await asyncio.wait_for(first, WAIT) == "done"
        with pytest.raises(ServerReplyError) as caught:
            await asyncio.wait_for(second, WAIT)
        assert caught.value.code == "shutting_down"
