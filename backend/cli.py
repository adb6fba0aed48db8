"""The back end's sub-commands of ``itasc-studio``: ``serve`` and ``bench-live``.

:mod:`studio.cli` imports this module and calls :func:`register` (see its
``COMMAND_MODULES``), so the engine's command line knows nothing of the web.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Any

DEFAULT_PROJECT = Path(__file__).resolve().parent.parent / "projects" / "trace_line"


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"ports are 0 to 65535, got {value}")
    return value


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


#: The packages of the ``web`` extra that the back end's commands import.
WEB_EXTRA_MODULES: tuple[str, ...] = ("fastapi", "uvicorn", "viser", "msgspec", "websockets")


def missing_web_modules() -> list[str]:
    """The packages of the ``web`` extra that cannot be imported here (none when installed).

    Imports them (the commands that ask import them next anyway), so a package that is
    present but broken counts as missing too.
    """
    missing = []
    for name in WEB_EXTRA_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    return missing


def _web_extra_missing(command: str) -> bool:
    """Print how to install the ``web`` extra when ``command`` cannot run without it."""
    missing = missing_web_modules()
    if not missing:
        return False
    print(f"error: `itasc-studio {command}` needs the web studio's packages, not installed "
          f"here ({', '.join(missing)}): install the `web` extra, e.g. "
          "`uv sync --extra web` or `pip install 'itasc-studio[web]'` (scripts/run does it)",
          file=sys.stderr)
    return True


def _command_serve(args: argparse.Namespace) -> int:
    if _web_extra_missing("serve"):
        return 1
    import uvicorn

    from backend.app import create_app
    from backend.runner import favour_control_thread
    from backend.security import resolve_token
    from backend.session import Session
    from backend.viewer import SceneMirror
    from studio.project.sandbox import start_workers

    token, generated = resolve_token(args.host, args.token)
    start_workers()  # the worker processes that read uploads (studio.project.sandbox)
    favour_control_thread()
    session = Session.open(Path(args.project), realtime=args.realtime, loop=args.loop)
    mirror = None if args.no_viewer else SceneMirror(session, port=args.viser_port)
    if mirror is not None:
        mirror.start()
    app = create_app(
        session,
        token=token,
        viewer_url=None,  # viser answers only the app's relay (backend.viser_guard)
        allow_hosts=args.allow_host,
        viewer_port=(lambda: mirror.port if mirror.server is not None else None)
        if mirror is not None
        else None,
    )
    shown_host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"iTaSC Studio: project {session.spec.name} ({session.project_dir})")
    print(f"  studio and API:  http://{shown_host}:{args.port}/   (API docs at /docs)")
    if mirror is not None:
        print(f"  3D view:         http://{shown_host}:{args.port}/viewer/   "
              f"(viser on {mirror.url} answers only this server's relay)")
    if token is not None:
        origin = "generated" if generated else "given"
        print(f"  token ({origin}): {token}")
        print("  send it as 'Authorization: Bearer TOKEN' or '?token=TOKEN'")
    try:
        uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level,
                    ws="websockets-sansio")
    finally:
        if mirror is not None:
            mirror.close()
    return 0


def _command_bench_live(args: argparse.Namespace) -> int:
    if _web_extra_missing("bench-live"):
        return 1
    from backend.bench import format_live_benchmark, run_live_benchmark

    figures = run_live_benchmark(
        Path(args.project),
        duration_s=args.duration,
        clients=args.clients,
        client_rate_hz=args.client_rate,
        viewer=not args.no_viewer,
        viser_port=args.viser_port,
        realtime=args.realtime,
        clients_in_process=args.clients_in_process,
        vkc_chains=args.vkc_chains,
        rate_hz=args.rate,
        loop=args.loop,
    )
    print(format_live_benchmark(figures))
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
        print(f"figures written to {args.json}")
    return 0 if figures["missed_percent"] <= 1.0 else 1


def register(commands: argparse._SubParsersAction[Any]) -> None:
    """Add ``serve`` and ``bench-live`` to the ``itasc-studio`` command line."""
    serve = commands.add_parser(
        "serve",
        help="start the web studio (REST + live WebSocket + 3D view) on a project",
        description="Open a project in a live session and serve it: the REST API and the "
        "WebSocket stream under /api (docs at /docs), and the 3D view (viser, bound to "
        "127.0.0.1). Binds 127.0.0.1 by default; any other host requires a token.",
    )
    serve.add_argument("project", nargs="?", default=str(DEFAULT_PROJECT), metavar="PROJECT_DIR",
                       help="the project folder (default: projects/trace_line)")
    serve.add_argument("--host", default="127.0.0.1",
                       help="address to bind (default 127.0.0.1; others require a token)")
    serve.add_argument("--port", type=_port, default=8000, help="HTTP port (default 8000)")
    serve.add_argument("--viser-port", type=_port, default=8080,
                       help="port of the 3D view (default 8080)")
    serve.add_argument("--token", default=None,
                       help="require this token (generated and printed for non-loopback hosts)")
    serve.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                       help="also answer to this host name (repeatable; without a token only "
                       "127.0.0.1, localhost and [::1] are answered, against DNS rebinding)")
    serve.add_argument("--no-viewer", action="store_true", help="do not start the 3D view")
    serve.add_argument("--realtime", action="store_true",
                       help="ask the OS for real-time scheduling of the control thread "
                       "(SCHED_FIFO; needs root or CAP_SYS_NICE)")
    serve.add_argument("--loop", choices=["process", "thread"], default="process",
                       help="run the control loop in a process of its own (default) or in "
                       "a thread of the server's process")
    serve.add_argument("--log-level", default="warning",
                       choices=["critical", "error", "warning", "info", "debug"])
    serve.set_defaults(handler=_command_serve)

    bench = commands.add_parser(
        "bench-live",
        help="measure real-time deadlines with live clients and the 3D view",
        description="Run a project at its rate in real time behind a real server with "
        "WebSocket clients and the viser mirror; print missed deadlines, worst lateness and "
        "stream latency. Exit 1 when more than 1 %% of the deadlines were missed.",
    )
    bench.add_argument("project", nargs="?", default=str(DEFAULT_PROJECT), metavar="PROJECT_DIR")
    bench.add_argument("--duration", type=_positive, default=60.0, metavar="S",
                       help="real time to run [s] (default 60)")
    bench.add_argument("--clients", type=int, default=3, help="WebSocket clients (default 3)")
    bench.add_argument("--client-rate", type=_positive, default=30.0, metavar="HZ",
                       help="stream rate of each client (default 30 Hz)")
    bench.add_argument("--no-viewer", action="store_true", help="without the viser mirror")
    bench.add_argument("--viser-port", type=_port, default=0,
                       help="port of the mirror (default: 8080 or the next free one)")
    bench.add_argument("--realtime", action="store_true",
                       help="real-time scheduling of the control thread (SCHED_FIFO)")
    bench.add_argument("--clients-in-process", action="store_true",
                       help="run the WebSocket clients in the server's process (default: "
                       "a process of their own, as browsers are)")
    bench.add_argument("--vkc-chains", action="store_true",
                       help="with the 3D view's VKC chains shown (teaching mode)")
    bench.add_argument("--rate", type=_positive, default=None, metavar="HZ",
                       help="control rate [Hz] (default: the project's)")
    bench.add_argument("--loop", choices=["process", "thread"], default="process",
                       help="the control loop in its own process (default, as serve runs "
                       "it) or in a thread of the server (for comparison)")
    bench.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    bench.set_defaults(handler=_command_bench_live)
