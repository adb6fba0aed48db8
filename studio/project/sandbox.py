"""Run untrusted parsing in a worker process with a hard time and memory limit.

A task package uploaded to the API, and a Lua configuration script, are read in a child
process (:func:`run_limited`), so that whatever they hold cannot

* hang the caller: the child is killed after ``timeout_s`` of wall-clock time, whatever it
  is doing (a loop inside ``pcall``, a regular expression, a C function);
* exhaust memory: the child's address space is limited (``resource.setrlimit``
  ``RLIMIT_AS``) to what it had at its start plus ``memory_bytes``; beyond that its
  allocations fail (``MemoryError``) or it dies;
* take the server's CPU time from its control thread: the child has its own interpreter
  and GIL; the caller only waits on a pipe.

A caller with threads (a server) gets children forked from a *fork server* (a small
process started once, with the parsing modules imported), so a multi-threaded process is
never forked and a child starts in about 10 ms. A single-threaded caller (the CLI) forks
itself: its child has every module at once, where a fork server would first start a
second interpreter (seconds on a loaded machine, counted in the CLI's answer).
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import resource
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

from studio.project.errors import ProjectError

T = TypeVar("T")

#: Default wall-clock limit of one call [s].
DEFAULT_TIMEOUT_S = 10.0
#: Default memory a call may add to the child's address space [bytes].
DEFAULT_MEMORY_BYTES = 256 << 20
#: Modules the fork server imports once, so children start ready.
PRELOAD = ["studio.project.packages", "studio.project.limits", "studio.project.lua_sandbox"]

_context_lock = threading.Lock()
_start_lock = threading.Lock()
_context: Any = None


class SandboxError(ProjectError):
    """The worker ran out of time or memory, or died (one line: why)."""


class WorkerError(ProjectError):
    """An exception the function raised in the worker, re-raised in the caller.

    ``kind`` is the exception's class name (``PackageError``, ``LuaConfigError``, ...).
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def _context_of_workers() -> Any:
    """``fork`` for a single-threaded caller, else the fork server (started once)."""
    global _context
    if threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    with _context_lock:
        if _context is None:
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload(PRELOAD)
            _context = context
        return _context


def _address_space() -> int:
    """The current process's virtual memory size [bytes] (``VmSize``)."""
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def _child(connection: multiprocessing.connection.Connection, memory_bytes: int,
           function: Callable[..., Any], args: tuple[Any, ...]) -> None:
    limit = _address_space() + memory_bytes
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    try:
        result = function(*args)
        connection.send(("ok", result))
    except MemoryError:
        connection.send(("memory", None))
    except ProjectError as error:
        connection.send(("error", (type(error).__name__, str(error))))
    except BaseException as error:  # a bug of the parser: reported, never a traceback
        last = traceback.extract_tb(error.__traceback__)[-1:]
        where = f" ({last[0].filename.rsplit('/', 1)[-1]}:{last[0].lineno})" if last else ""
        connection.send(("error", (type(error).__name__,
                                   f"{type(error).__name__}: {error}{where}")))
    finally:
        connection.close()


def _start_without_main(process: Any) -> None:
    """Start ``process`` without re-importing the caller's ``__main__`` in the child.

    multiprocessing runs the main script (or module) again in every child so that its
    functions can be unpickled; ours live in importable modules, and the main script of a
    server or a benchmark imports the whole web stack (seconds under load). The child's
    preparation data is given without it.
    """
    from multiprocessing import spawn

    with _start_lock:
        original = spawn.get_preparation_data

        def without_main(name: str) -> dict[str, Any]:
            data: dict[str, Any] = original(name)
            return {k: v for k, v in data.items() if not k.startswith("init_main")}

        spawn.get_preparation_data = without_main
        try:
            process.start()
        finally:
            spawn.get_preparation_data = original


def run_limited(
    function: Callable[..., T],
    *args: Any,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    memory_bytes: int = DEFAULT_MEMORY_BYTES,
) -> T:
    """``function(*args)`` in a worker process, within ``timeout_s`` and ``memory_bytes``.

    ``function`` must be a module-level function; arguments and result are pickled.

    Raises:
        SandboxError: out of time, out of memory, or the worker died.
        WorkerError: ``function`` raised (its class name in ``kind``, its message).
    """
    context = _context_of_workers()
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(sender, memory_bytes, function, args),
                              daemon=True)
    try:
        _start_without_main(process)
    except OSError as error:  # no fork server, no file descriptors, ...
        sender.close()
        receiver.close()
        raise SandboxError(f"could not start a worker process: {error}") from None
    sender.close()
    deadline = time.monotonic() + timeout_s
    try:
        if not receiver.poll(max(0.0, deadline - time.monotonic())):
            raise SandboxError(f"took longer than {timeout_s:g} s (stopped)")
        try:
            kind, payload = receiver.recv()
        except (EOFError, OSError):
            raise SandboxError(_death(process)) from None
    finally:
        if process.is_alive():
            process.kill()
        process.join(5)
        receiver.close()
    if kind == "ok":
        result: T = payload
        return result
    if kind == "memory":
        raise SandboxError(f"needed more than {memory_bytes >> 20} MB of memory (stopped)")
    name, message = payload
    raise WorkerError(name, message)


def _death(process: Any) -> str:
    process.join(5)
    code = process.exitcode
    if code is not None and code < 0:
        return f"the worker was stopped by signal {-code} (out of memory?)"
    return f"the worker ended without an answer (exit code {code})"


def start_workers() -> None:
    """Start the fork server now, in the background (a server calls this at its start so
    that the first upload does not wait for it)."""
    threading.Thread(target=run_limited, args=(int, 0), name="itasc-sandbox-start",
                     daemon=True).start()


__all__ = ["SandboxError", "WorkerError", "run_limited", "start_workers"]
