"""``itasc-studio bench-live``: the real-time runner under load.

A project at its rate in real time for a while, with WebSocket clients at 30 Hz and the
viser mirror running, served by a real uvicorn on a loopback port. Prints missed deadlines
(the target is ≤ 1 %), worst lateness, tick times, stream latency (receipt − publication,
same clock) and the mirror's update time.

The WebSocket clients run in a process of their own by default, as browsers do: in the
server's process their JSON decoding would compete for the GIL with the control thread,
which no real client does (``clients_in_process=True`` measures that case).
"""

from __future__ import annotations

import asyncio
import json
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import websockets

# the server's modules are imported in run_live_benchmark: the client process
# (``python -m backend.bench``) needs only websockets


#: Ticks of the headless reference (:func:`headless_tick_median`), after a warm-up of a tenth.
HEADLESS_TICKS = 2000


def headless_tick_median(
    project_dir: Path, *, rate_hz: float | None = None, realtime: bool = False,
    ticks: int = HEADLESS_TICKS,
) -> float:
    """Median wall time [s] of the project's tick run back to back in a thread of its own
    (no server, no clients; ``SCHED_FIFO`` with ``realtime``): the reference that the live
    tick's mean is compared with. The skills tick too, as in the live run."""
    from backend.realtime import make_thread_realtime
    from backend.runner import Runner
    from backend.session import Session

    session = Session.open(project_dir, rate_hz=rate_hz, loop="thread")
    runner = session.runner
    assert isinstance(runner, Runner)
    times: list[float] = []

    def measure() -> None:
        if realtime:
            make_thread_realtime()
        runner.step(1)  # starts the skills
        for _ in range(ticks + ticks // 10):
            started = time.perf_counter()
            runner.step(1)
            times.append(time.perf_counter() - started)

    thread = threading.Thread(target=measure, name="itasc-headless")
    thread.start()
    thread.join()
    return statistics.median(times[ticks // 10:])


def paced_tick_mean(
    project_dir: Path, *, rate_hz: float | None = None, realtime: bool = False,
    duration_s: float = 3.0, lift_web_threads: bool = True, pin_cpu: bool = True,
    loop: str = "thread",
) -> float:
    """Mean tick time [s] of the project run by its runner at its rate in real time for
    ``duration_s``, with no server, clients or 3D view: the live run's conditions less the
    web side (a tick that follows a sleep finds colder caches than one run back to back).
    ``loop``: the runner in a thread here or in a loop process (then this process's threads
    keep their normal scheduling, as the live run's web side does)."""
    from backend.runner import Runner
    from backend.session import Session

    session = Session.open(project_dir, realtime=realtime, rate_hz=rate_hz,
                           loop="process" if loop == "process" else "thread")
    session.runner.lift_web_threads = lift_web_threads
    session.runner.pin_cpu = pin_cpu
    session.start()
    try:
        session.submit("start", Runner.start).result(30.0)
        time.sleep(duration_s)
        session.submit("stop", Runner.stop).result(30.0)
        return session.runner.stats.tick_time_mean_s
    finally:
        session.close()


def _percentile(values: list[float], fraction: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


async def _client(
    url: str, rate: float, stop: threading.Event, connected: Callable[[], None]
) -> dict[str, Any]:
    latencies: list[float] = []
    frames = 0
    async with websockets.connect(f"{url}?rate={rate}", max_size=None) as socket:
        connected()
        while not stop.is_set():
            try:
                text = await asyncio.wait_for(socket.recv(), timeout=0.5)
            except TimeoutError:
                continue
            received = time.time()
            message = json.loads(text)
            if message.get("type") == "frame" and message.get("state") == "running":
                frames += 1
                latencies.append(received - float(message["wall"]))
    return {"frames": frames, "latencies_s": latencies}


def _run_clients(url: str, count: int, rate: float, stop: threading.Event,
                 out: list[dict[str, Any]], ready: Callable[[], None] = lambda: None) -> None:
    """Run ``count`` clients until ``stop``; ``ready()`` once all of them are connected."""
    done = [0]

    def connected() -> None:
        done[0] += 1
        if done[0] == count:
            ready()

    async def main() -> None:
        results = await asyncio.gather(
            *(_client(url, rate, stop, connected) for _ in range(count))
        )
        out.extend(results)

    asyncio.run(main())


def _clients_main(argv: list[str]) -> int:
    """``python -m backend.bench URL COUNT RATE``: run the clients until stdin closes, then
    print their results as JSON (the benchmark's client process)."""
    url, count, rate = argv[0], int(argv[1]), float(argv[2])
    stop = threading.Event()
    results: list[dict[str, Any]] = []

    def wait_for_stdin() -> None:
        sys.stdin.read()
        stop.set()

    threading.Thread(target=wait_for_stdin, daemon=True).start()
    _run_clients(url, count, rate, stop, results, ready=lambda: print("ready", flush=True))
    print(json.dumps(results))
    return 0


class _ClientProcess:
    """The benchmark's WebSocket clients in a child process."""

    def __init__(self, url: str, count: int, rate: float) -> None:
        self._process = subprocess.Popen(
            [sys.executable, "-m", "backend.bench", url, str(count), str(rate)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )

    def wait_ready(self) -> None:
        """Return once every client is connected."""
        assert self._process.stdout is not None
        line = self._process.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError("the benchmark's WebSocket clients did not connect")

    def finish(self, timeout: float = 20.0) -> list[dict[str, Any]]:
        """Stop the clients and collect their results."""
        out, _err = self._process.communicate(input="", timeout=timeout)
        results: list[dict[str, Any]] = json.loads(out.strip().splitlines()[-1])
        return results


def cpu_steal_ticks() -> tuple[int, int] | None:
    """The machine's CPU time so far as (steal, total) clock ticks (Linux ``/proc/stat``:
    steal is the time a virtual machine's CPUs waited for the host), or None."""
    try:
        with open("/proc/stat", encoding="ascii") as stat:
            fields = [int(x) for x in stat.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    return (fields[7], sum(fields)) if len(fields) == 8 else None


def _steal_percent(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float:
    if before is None or after is None or after[1] <= before[1]:
        return float("nan")
    return 100.0 * (after[0] - before[0]) / (after[1] - before[1])


def _timed_run(url: str, mirror: Any, duration_s: float) -> dict[str, Any]:
    """Run the served session for ``duration_s`` once the mirror has drawn its scene (the
    first update builds it, meshes: about a second of Python; setup, not the steady state
    measured here); returns the status of the stop, with ``steal_percent``: the share of
    the machine's CPU time its host took during the run (``nan`` where not known)."""
    import httpx

    deadline = time.monotonic() + 60.0
    while mirror is not None and not mirror.update_times_s and time.monotonic() < deadline:
        time.sleep(0.05)
    with httpx.Client(base_url=url, timeout=30.0) as http:
        time.sleep(1.0)  # clients connected
        http.post("/api/run/start").raise_for_status()
        steal = cpu_steal_ticks()
        time.sleep(duration_s)
        status: dict[str, Any] = http.post("/api/run/stop").json()
    status["steal_percent"] = _steal_percent(steal, cpu_steal_ticks())
    return status


def run_live_benchmark(
    project_dir: Path,
    *,
    duration_s: float = 60.0,
    clients: int = 3,
    client_rate_hz: float = 30.0,
    viewer: bool = True,
    viser_port: int = 0,
    realtime: bool = False,
    clients_in_process: bool = False,
    vkc_chains: bool = False,
    rate_hz: float | None = None,
    lift_web_threads: bool = True,
    pin_cpu: bool = True,
    loop: str = "process",
) -> dict[str, Any]:
    """Run the benchmark; returns its figures (see :func:`format_live_benchmark`).

    ``loop``: the control loop in a process of its own (``process``, as ``serve`` runs
    it) or a thread of the server's process (``thread``, for comparison); its statistics
    are the loop's own, carried in its frames.
    ``rate_hz`` overrides the project's control rate [Hz]. With ``realtime``,
    ``lift_web_threads`` and ``pin_cpu`` switch the runner's two measures besides its own
    ``SCHED_FIFO`` (:func:`backend.realtime.take_control_thread_realtime`) for comparison.
    The headless tick of the same project is measured first (:func:`headless_tick_median`)."""
    from backend.app import create_app
    from backend.runner import favour_control_thread
    from backend.server import ServerThread, free_port
    from backend.session import Session
    from backend.viewer import SceneMirror, viewer_options

    references = {
        "headless_tick_median_s": headless_tick_median(project_dir, rate_hz=rate_hz,
                                                       realtime=realtime),
        "paced_tick_mean_s": paced_tick_mean(project_dir, rate_hz=rate_hz, realtime=realtime,
                                             lift_web_threads=lift_web_threads,
                                             pin_cpu=pin_cpu, loop=loop)}
    favour_control_thread()
    session = Session.open(project_dir, realtime=realtime, rate_hz=rate_hz,
                           loop="thread" if loop == "thread" else "process")
    session.runner.lift_web_threads, session.runner.pin_cpu = lift_web_threads, pin_cpu
    viewer_options(session).show_vkc_chains = vkc_chains
    mirror = SceneMirror(session, port=viser_port or free_port()) if viewer else None
    app = create_app(session)
    server = ServerThread(app)
    server.start()
    if mirror is not None:
        mirror.start()
    stop = threading.Event()
    results: list[dict[str, Any]] = []
    ws_url = f"ws://{server.host}:{server.port}/api/live"
    client_thread = threading.Thread(
        target=_run_clients, args=(ws_url, clients, client_rate_hz, stop, results), daemon=True
    )
    client_process: _ClientProcess | None = None
    try:
        if clients_in_process:
            client_thread.start()
        else:
            client_process = _ClientProcess(ws_url, clients, client_rate_hz)
            client_process.wait_ready()
        status = _timed_run(server.url, mirror, duration_s)
        stop.set()
        if client_process is not None:
            results = client_process.finish()
            client_process = None
        else:
            client_thread.join(10.0)
    finally:
        if client_process is not None:
            client_process.finish()
        stop.set()
        if mirror is not None:
            mirror.close()
        server.stop()
    options = {"duration_s": duration_s, "clients": clients, "client_rate_hz": client_rate_hz,
               "viewer": viewer, "clients_in_process": clients_in_process,
               "vkc_chains": vkc_chains, "loop": loop, **references}
    return _figures(session, status, results, mirror, options)


def _figures(session: Any, status: dict[str, Any], results: list[dict[str, Any]],
             mirror: Any, options: dict[str, Any]) -> dict[str, Any]:
    """The benchmark's figures from the run's final status, the clients and the mirror."""
    stats = status["stats"]
    latencies = [x for r in results for x in r["latencies_s"]]
    mirror_times = list(mirror.update_times_s) if mirror is not None else []
    chain_times = list(mirror.chain_times_s) if mirror is not None else []
    mirror_cpu = list(mirror.update_cpu_s) if mirror is not None else []
    return {
        "project": session.spec.name,
        "rate_hz": status["rate_hz"],
        **{key: options[key] for key in ("duration_s", "clients", "client_rate_hz", "viewer",
                                          "clients_in_process")},
        "realtime": session.runner.realtime_active,
        "ticks": stats["ticks"],
        "late_ticks": stats["late_ticks"],
        "late_percent": 100.0 * stats["late_fraction"],
        "missed_percent": 100.0 * stats["missed_fraction"],
        "worst_lateness_ms": stats["worst_lateness_ms"],
        "skipped_periods": stats["skipped_periods"],
        "tick_mean_us": stats["tick_mean_us"],
        "tick_max_us": stats["tick_max_us"],
        "loop": options["loop"],
        "tick_cpu_mean_us": 1e6 * session.runner.stats.tick_cpu_mean_s,
        "publish_mean_us": 1e6 * session.runner.stats.publish_time_mean_s,
        # the loop process's sender: a frame's encoding (in the loop's idle time), drops
        "frame_encoding_us": 1e6 * getattr(session.runner, "link_figures", {}).get(
            "encode_mean_s", float("nan")),
        "frames_dropped": getattr(session.runner, "link_figures", {}).get("dropped_frames"),
        # of them: live frames that waited too long for the control thread's idle time
        "frames_dropped_overdue": getattr(session.runner, "link_figures", {}).get(
            "dropped_overdue"),
        # frames that found no idle time in the control thread: the sender encoded them
        "frames_encoded_by_sender": getattr(session.runner, "link_figures", {}).get(
            "encoded_by_sender"),
        "steal_percent": status.get("steal_percent", float("nan")),
        "headless_tick_median_us": 1e6 * options["headless_tick_median_s"],
        "live_over_headless": stats["tick_mean_us"] / (
            1e6 * options["headless_tick_median_s"]),
        "paced_tick_mean_us": 1e6 * options["paced_tick_mean_s"],
        "live_over_paced": stats["tick_mean_us"] / (1e6 * options["paced_tick_mean_s"]),
        "control_cpu": session.runner.control_cpu,
        "web_threads_lifted": session.runner.realtime_active and session.runner.lift_web_threads,
        "frames_per_client": [r["frames"] for r in results],
        "stream_latency_ms": {
            "median": 1e3 * statistics.median(latencies) if latencies else float("nan"),
            "p99": 1e3 * _percentile(latencies, 0.99),
            "max": 1e3 * max(latencies) if latencies else float("nan"),
        },
        "viewer_update_ms": {
            "median": 1e3 * statistics.median(mirror_times) if mirror_times else float("nan"),
            "max": 1e3 * max(mirror_times) if mirror_times else float("nan"),
            "cpu_median": 1e3 * statistics.median(mirror_cpu) if mirror_cpu else float("nan"),
        },
        "vkc_chains": options["vkc_chains"],
        "vkc_chains_ms": {
            "median": 1e3 * statistics.median(chain_times) if chain_times else float("nan"),
            "p90": 1e3 * _percentile(chain_times, 0.9),
        },
    }


def format_live_benchmark(figures: dict[str, Any]) -> str:
    """The figures as a few lines of text."""
    latency = figures["stream_latency_ms"]
    mirror = figures["viewer_update_ms"]
    expected = figures["rate_hz"] * figures["duration_s"]
    return "\n".join(
        [
            f"live benchmark: {figures['project']} at {figures['rate_hz']:g} Hz real time for "
            f"{figures['duration_s']:g} s, {figures['clients']} WebSocket clients at "
            f"{figures['client_rate_hz']:g} Hz "
            f"({'in the server process' if figures.get('clients_in_process') else 'own process'}), "
            f"viser mirror {'on' if figures['viewer'] else 'off'}, real-time scheduling "
            f"{'on' if figures.get('realtime') else 'off'}, control loop in "
            f"{'a thread of the server' if figures.get('loop') == 'thread' else 'its own process'}",
            f"ticks: {figures['ticks']} (expected about {expected:.0f}); missed deadlines: "
            f"{figures['missed_percent']:.3f} % (target <= 1 %) = {figures['late_ticks']} late "
            f"ticks + {figures['skipped_periods']} slots skipped after stalls; "
            f"worst lateness {figures['worst_lateness_ms']:.2f} ms",
            f"tick time: mean {figures['tick_mean_us']:.0f} us (CPU "
            f"{figures['tick_cpu_mean_us']:.0f} us), max {figures['tick_max_us']:.0f} us; "
            f"headless median {figures['headless_tick_median_us']:.0f} us: live mean / "
            f"headless median {figures['live_over_headless']:.2f} (target <= 1.2); paced "
            f"without the web side: mean {figures['paced_tick_mean_us']:.0f} us, live / "
            f"paced {figures['live_over_paced']:.2f}"
            + ("; web threads SCHED_FIFO below the runner"
               if figures.get("web_threads_lifted") else "")
            + (f"; runner pinned to CPU {figures['control_cpu']}"
               if figures.get("control_cpu") is not None else "")
            + f"; publication (snapshot, listeners) mean {figures.get('publish_mean_us', 0):.0f} us"
            + (f"; frame encoding in the loop process {figures['frame_encoding_us']:.0f} us, "
               f"{figures['frames_dropped']} frames dropped "
               f"({figures.get('frames_dropped_overdue')} of them live and overdue), "
               f"{figures.get('frames_encoded_by_sender')} encoded by the sender (overdue)"
               if figures.get("frames_dropped") is not None else "")
            + f"; the host took {figures.get('steal_percent', float('nan')):.1f} % of the "
              "machine's CPU time (steal)",
            f"stream: frames per client {figures['frames_per_client']}; latency median "
            f"{latency['median']:.2f} ms, p99 {latency['p99']:.2f} ms, "
            f"max {latency['max']:.2f} ms",
            f"viser mirror update: CPU median {mirror.get('cpu_median', float('nan')):.2f} ms; "
            f"wall (waits for the runner's idle time included) median "
            f"{mirror['median']:.2f} ms, max {mirror['max']:.2f} ms"
            + (f"; VKC chains median {figures['vkc_chains_ms']['median']:.2f} ms"
               if figures.get("vkc_chains") else ""),
        ]
    )


if __name__ == "__main__":
    raise SystemExit(_clients_main(sys.argv[1:]))
