"""Running the app under uvicorn: in the foreground (``serve``) or in a thread (tests,
benchmarks), on a loopback port chosen by the system."""

from __future__ import annotations

import socket
import threading
import time

import uvicorn
from fastapi import FastAPI
from starlette.types import Message, Scope

#: A path that no route answers: a request for it walks every route.
WARM_UP_PATH = "/api/__warm_up__"


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


async def warm_routes(app: FastAPI) -> int:
    """Have FastAPI build the route state it builds lazily, on the first request that walks
    the routes (every route's pydantic fields and validators), now.

    Measured on laser_tracing (2-core VM, load 9-17): that first request took 0.5-2.6 s of
    Python, and when it is the first structural edit of a running session it runs beside the
    control loop, in the GIL's 0.5 ms slices, for that whole time (the first edit of
    ``benchmarks/bench_live_edits.py`` answered in 0.1-1.2 s and cost tens of late
    ticks). Called from the app's lifespan, before the runner starts: a ``GET`` of
    :data:`WARM_UP_PATH` handed straight to the router (past the middleware: no token is
    needed, nothing is logged) answers 404 and leaves every route built. Returns the status
    of that answer.
    """
    status = [0]

    async def receive() -> Message:
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message: Message) -> None:
        if message["type"] == "http.response.start":
            status[0] = int(message["status"])

    scope: Scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "GET",
        "scheme": "http", "path": WARM_UP_PATH, "raw_path": WARM_UP_PATH.encode(),
        "root_path": "", "query_string": b"", "headers": [],
        "client": ("127.0.0.1", 0), "server": ("127.0.0.1", 0),
    }
    await app.router(scope, receive, send)
    return status[0]


class ServerThread:
    """uvicorn serving ``app`` in a background thread, until :meth:`stop`.

    Args:
        app: the ASGI app.
        host: address to bind (loopback in tests).
        port: port (0: a free one).
    """

    def __init__(self, app: FastAPI, host: str = "127.0.0.1", port: int = 0) -> None:
        self.host = host
        self.port = port or free_port(host)
        config = uvicorn.Config(
            app, host=host, port=self.port, log_level="warning", lifespan="on",
            ws="websockets-sansio",
        )
        self.server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self.server.run, name="uvicorn", daemon=True)

    @property
    def url(self) -> str:
        """``http://host:port``."""
        return f"http://{self.host}:{self.port}"

    def start(self, timeout: float = 30.0) -> None:
        """Start serving; returns once uvicorn accepts connections."""
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self.server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"uvicorn did not start on {self.url}")
            time.sleep(0.02)

    def stop(self, timeout: float = 15.0) -> None:
        """Ask uvicorn to shut down (closing the app's lifespan) and wait for it."""
        self.server.should_exit = True
        self._thread.join(timeout)
        if self._thread.is_alive():
            self.server.force_exit = True
            self._thread.join(timeout)
