"""A ``commserver serve`` child process on free ports, for scripts, notebooks and tests."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
from collections.abc import Sequence
from types import TracebackType
from typing import Self

PORTS = ["--robot-port", "0", "--environment-port", "0", "--control-port", "0"]
_LISTENING = re.compile(r'"endpoint": "(\w+)".*"port": (\d+)')


class LocalServer:
    """``with LocalServer() as server: server.ports["robot"]``: the server runs on loopback
    ports the OS picked, with no HTTP face, and is killed and reaped on exit."""

    def __init__(self, *args: str, timeout: float = 60.0) -> None:
        self.args: Sequence[str] = args  # more `serve` flags, e.g. "--seed", "3"
        self.timeout = timeout
        self.host = "127.0.0.1"
        self.ports: dict[str, int] = {}
        self._process: subprocess.Popen[str] | None = None
        self._reader: threading.Thread | None = None

    def __enter__(self) -> Self:
        command = [sys.executable, "-m", "commserver", "serve", *PORTS, "--http-port", ""]
        self._process = subprocess.Popen(
            [*command, "--log-format", "json", *self.args], stderr=subprocess.PIPE, text=True
        )
        up = threading.Event()
        self._reader = threading.Thread(target=self._drain, args=(up,), daemon=True)
        self._reader.start()
        up.wait(self.timeout)
        if len(self.ports) < 3:
            self.__exit__(None, None, None)
            raise RuntimeError("commserver serve did not start listening")
        return self

    def _drain(self, up: threading.Event) -> None:
        # Every log line is read, so the server never blocks on a full stderr pipe.
        assert self._process is not None
        assert self._process.stderr is not None
        for line in self._process.stderr:
            if '"listening"' in line and (match := _LISTENING.search(line)):
                self.ports[match[1]] = int(match[2])
                if len(self.ports) == 3:
                    up.set()
        up.set()

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._process is not None:
            self._process.kill()
            self._process.wait(self.timeout)
            if self._reader is not None:
                self._reader.join(self.timeout)
            assert self._process.stderr is not None
            self._process.stderr.close()
            self._process = None
