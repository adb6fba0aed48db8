"""``itasc-studio serve`` and ``itasc-studio bench-live``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.bench import cpu_steal_ticks, format_live_benchmark, run_live_benchmark
from studio.cli import build_parser, main


def test_serve_and_bench_live_are_registered(capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("serve", "bench-live"):
        with pytest.raises(SystemExit) as done:
            main([command, "--help"])
        assert done.value.code == 0
    text = capsys.readouterr().out
    assert "--viser-port" in text and "--token" in text and "--clients" in text
    args = build_parser().parse_args(["serve"])
    assert (args.host, args.port, args.viser_port, args.token) == ("127.0.0.1", 8000, 8080, None)
    assert Path(args.project).name == "trace_line"


def test_serve_rejects_a_bad_port(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["serve", "--port", "70000"])
    assert "65535" in capsys.readouterr().err


def test_a_short_live_benchmark(project_dir: Path, tmp_path: Path) -> None:
    """Wall-clock figures are only checked for plausibility (the machine may be loaded)."""
    figures = run_live_benchmark(project_dir, duration_s=1.5, clients=2, viewer=True)
    assert figures["ticks"] > 0 and figures["clients"] == 2
    assert all(count > 0 for count in figures["frames_per_client"])
    assert figures["stream_latency_ms"]["median"] >= 0.0
    text = format_live_benchmark(figures)
    assert "missed deadlines" in text and "steal" in text
    out = tmp_path / "figures.json"
    out.write_text(json.dumps(figures))
    assert json.loads(out.read_text())["project"] == "trace_line"


def test_bench_live_flag_runs_the_live_benchmark(project_dir: Path, tmp_path: Path) -> None:
    """`itasc-studio bench --live` is the same benchmark as `bench-live`; ``--rate``
    overrides the project's rate (trace_line's is 500 Hz)."""
    out = tmp_path / "live.json"
    main(["bench", "--live", "--project", str(project_dir), "--duration", "1", "--rate", "250",
          "--json", str(out)])
    figures = json.loads(out.read_text())
    assert figures["project"] == "trace_line" and figures["clients"] == 3
    assert figures["ticks"] > 0 and figures["rate_hz"] == 250.0
    assert figures["headless_tick_median_us"] > 0.0 and figures["tick_cpu_mean_us"] > 0.0


@pytest.mark.skipif(cpu_steal_ticks() is None, reason="no /proc/stat")
def test_the_machine_s_cpu_steal_is_read_from_proc_stat() -> None:
    """The benchmark quotes the share of CPU time the host took (a virtual machine's
    steal): two readings of /proc/stat's first line, steal within the total."""
    first, second = cpu_steal_ticks(), cpu_steal_ticks()
    assert first is not None and second is not None
    assert 0 <= first[0] <= first[1] and second[0] >= first[0] and second[1] >= first[1]
