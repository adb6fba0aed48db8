"""The benchmark applications: the N-Panda scale family builds, converges and solves."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from studio.bench_applications import (
    SCALE_SIZES,
    growth_exponent,
    pandas_application,
    pandas_project,
)


def test_pandas_project_has_three_levels_per_panda() -> None:
    data = pandas_project(4)
    assert [r["name"] for r in data["robots"]] == [f"Panda_{i}" for i in range(1, 5)]
    ccs = data["constraint_controllers"]
    assert len(ccs) == 12
    assert sorted({cc["priority"] for cc in ccs}) == [1, 2, 3]
    assert data["solver"]["joint_limits"] == {"margin": 0.02, "gain": 10.0}
    with pytest.raises(ValueError, match="at least 1"):
        pandas_project(0)


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("solver", ["wdls", "weighted_qp", "cascade_qp"])
def test_pandas_track_the_line_and_hold_the_orientation(n: int, solver: str) -> None:
    app = pandas_application(n, solver)
    assert app.scene.n_joints == 7 * n
    assert [len(level.ydot) for level in app.levels] == [3 * n, 3 * n, 7 * n]
    for _ in range(500):  # 1 s: the line runs at 0.1 m/s
        qdot = app.tick()
        assert np.all(np.isfinite(qdot))
    for i in range(1, n + 1):
        position = app.ccs[f"CC_Position_{i}"]
        orientation = app.ccs[f"CC_Orientation_{i}"]
        # the tool moved along the line (at most 0.1 m/s for 1 s) and follows it closely
        assert 0.05 < position.yd[1] + 0.15 <= 0.1 + 1e-9
        np.testing.assert_allclose(position.yd[[0, 2]], [0.0, 0.05])
        np.testing.assert_allclose(position.y, position.yd, atol=1e-4)
        # (the weighted QP trades level 2 softly against the posture: 0.4 mrad here)
        np.testing.assert_allclose(orientation.y, orientation.yd, atol=1e-3)
    if app.joint_limits is not None:  # QP solvers: the bounds hold
        lower, upper = app.last_tick_bounds or (None, None)
        assert lower is not None and upper is not None
        assert np.all(app.last_tick_qdot >= lower - 1e-9)
        assert np.all(app.last_tick_qdot <= upper + 1e-9)


def test_the_pandas_are_independent() -> None:
    """N Pandas with the same start and task move exactly as one does."""
    one, two = pandas_application(1), pandas_application(2)
    for _ in range(200):
        qdot_one = one.tick()
        qdot_two = two.tick()
    np.testing.assert_allclose(qdot_two[:7], qdot_one, atol=1e-9)
    np.testing.assert_allclose(qdot_two[7:], qdot_one, atol=1e-9)


def test_growth_exponent_is_the_slope_in_log_log() -> None:
    sizes = SCALE_SIZES
    assert growth_exponent(sizes, [5.0 * n for n in sizes]) == pytest.approx(1.0)
    assert growth_exponent(sizes, [3.0 * n**2 for n in sizes]) == pytest.approx(2.0)
    assert growth_exponent(sizes, [7.0 for _ in sizes]) == pytest.approx(0.0, abs=1e-12)


def _benchmarking_with_pink() -> tuple[Any, str]:
    """studio.solvers.benchmarking and pink's backend (the test skips without pink)."""
    benchmarking = pytest.importorskip("studio.solvers.benchmarking")
    backend = benchmarking.pink_backend()
    if backend is None:
        pytest.skip("pink (the bench extra) is not installed")
    return benchmarking, str(backend)


def test_pink_is_measured_in_turns_with_the_other_ticks() -> None:
    """With ``against``, pink's rounds of 50 steps alternate with each other tick's rounds
    (round-robin, after all warmed up), and each ratio is that of the two medians over all
    rounds."""
    benchmarking, backend = _benchmarking_with_pink()
    order: list[tuple[str, int]] = []
    run_pink = benchmarking.PinkStepper.run

    def pink_run(self: object, ticks: int) -> np.ndarray:
        order.append(("pink", ticks))
        samples: np.ndarray = run_pink(self, ticks)
        return samples

    def fake(label: str, value: float) -> tuple[str, Callable[[int], np.ndarray]]:
        def run(ticks: int) -> np.ndarray:
            order.append((label, ticks))
            return np.full(ticks, value)
        return label, run

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(benchmarking.PinkStepper, "run", pink_run)
        entry = benchmarking.time_pink(
            backend, ticks=150, warmup=20, against=[fake("one", 2.0), fake("two", 4.0)]
        )
    rounds = benchmarking.ROUND_TICKS
    assert order == [("pink", 20), ("one", 20), ("two", 20)] + [
        ("pink", rounds), ("one", rounds), ("two", rounds)] * 3
    assert entry["samples"] == 150
    assert entry["interleaved_rounds"] == 3
    assert entry["one_us_median"] == 2.0
    assert entry["two_us_median"] == 4.0
    assert entry["ratio_pink_over_one"] == entry["tick_us_median"] / 2.0
    assert entry["ratio_pink_over_two"] == entry["tick_us_median"] / 4.0


def test_in_turns_is_round_robin_and_refuses_twin_labels() -> None:
    benchmarking = pytest.importorskip("studio.solvers.benchmarking")
    calls: list[str] = []

    def run(label: str) -> Callable[[int], np.ndarray]:
        def ticks(n: int) -> np.ndarray:
            calls.append(label)
            return np.arange(n, dtype=float) + 10.0 * len(calls)
        return ticks

    samples = benchmarking.in_turns([("a", run("a")), ("b", run("b"))], rounds=2, round_ticks=3)
    assert calls == ["a", "b", "a", "b"]
    np.testing.assert_array_equal(samples["a"], [10, 11, 12, 30, 31, 32])
    np.testing.assert_array_equal(samples["b"], [20, 21, 22, 40, 41, 42])
    with pytest.raises(ValueError, match="labels must differ"):
        benchmarking.in_turns([("a", run("a")), ("a", run("a"))], rounds=1)


def test_pink_ratios_come_from_rounds_in_turns_with_the_weighted_qp() -> None:
    """qp_benchmark_cases: our three solvers one after the other, then pink, a weighted QP
    of its own and the ``against`` tick in round-robin rounds; ``ratio_pink_over_weighted_qp``
    is pink's median over the weighted QP's *interleaved* median, not over the separate
    ``panda_frame/weighted_qp`` entry (here the steppers' times are replaced: 1 µs in the
    separate runs, 3 µs in the rounds, 2 µs for the other tick)."""
    benchmarking, _ = _benchmarking_with_pink()
    order: list[tuple[str, int]] = []
    run_pink = benchmarking.PinkStepper.run
    run_solver = benchmarking.SolverStepper.run

    def pink_run(self: object, ticks: int) -> np.ndarray:
        order.append(("pink", ticks))
        samples: np.ndarray = run_pink(self, ticks)
        return samples

    def solver_run(self: Any, ticks: int) -> np.ndarray:
        run_solver(self, ticks)  # the real steps: the stepper's state goes on
        order.append((self.solver.name, ticks))
        interleaved = ("pink", 50) in order
        return np.full(ticks, 3.0 if interleaved else 1.0)

    def other(ticks: int) -> np.ndarray:
        order.append(("other", ticks))
        return np.full(ticks, 2.0)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(benchmarking.PinkStepper, "run", pink_run)
        patch.setattr(benchmarking.SolverStepper, "run", solver_run)
        cases = benchmarking.qp_benchmark_cases(quick=True, against=[("other", other)])
    separate = [(name, n) for name in ("weighted_qp", "cascade_qp", "wdls") for n in (50, 300)]
    rounds = [("pink", 50), ("weighted_qp", 50), ("other", 50)]
    assert order == separate + rounds + rounds * 6  # the warm-ups, then six rounds
    assert cases["panda_frame/weighted_qp"]["tick_us_median"] == 1.0
    entry = cases["panda_frame/pink"]
    assert entry["samples"] == 300
    assert entry["interleaved_rounds"] == 6
    assert entry["weighted_qp_us_median"] == 3.0
    assert entry["ratio_pink_over_weighted_qp"] == entry["tick_us_median"] / 3.0
    assert entry["other_us_median"] == 2.0
    assert entry["ratio_pink_over_other"] == entry["tick_us_median"] / 2.0
    assert cases["panda_frame/cascade_qp_3"]["ratio_cascade_over_weighted_qp"] == 1.0


@pytest.mark.parametrize(
    ("solver", "split", "bounds"),
    [("weighted_qp", False, True), ("cascade_qp", True, True), ("wdls", False, False)],
)
def test_the_solver_stepper_goes_on_between_runs(solver: str, split: bool, bounds: bool) -> None:
    """60 ticks in rounds of 20 are the trajectory of 60 ticks one at a time and of one run
    of 60, bit for bit (the problem's q and time and the solver's warm start go on)."""
    benchmarking = pytest.importorskip("studio.solvers.benchmarking")
    from studio.solvers import make_solver

    def stepper() -> Any:
        return benchmarking.SolverStepper(make_solver(solver), split=split, bounds=bounds)

    one_at_a_time, in_rounds, in_one_run = stepper(), stepper(), stepper()
    trajectory = []
    for _ in range(60):
        one_at_a_time.run(1)
        trajectory.append(one_at_a_time.problem.q.copy())
    for k in range(3):
        samples = in_rounds.run(20)
        assert samples.shape == (20,) and np.all(samples > 0.0)
        np.testing.assert_array_equal(in_rounds.problem.q, trajectory[20 * k + 19])
    in_one_run.run(60)
    np.testing.assert_array_equal(in_one_run.problem.q, trajectory[-1])
    assert in_rounds.problem.time == in_one_run.problem.time == one_at_a_time.problem.time
    assert not np.array_equal(trajectory[0], trajectory[-1])  # it moved
    assert len(in_rounds.solve_s) == 60
    in_rounds.clear()
    in_rounds.run(5)
    assert len(in_rounds.solve_s) == 5
    assert 0 <= in_rounds.certified <= 5


def test_the_table_says_which_figures_are_interleaved() -> None:
    from studio.bench import format_benchmarks

    pink = {"tick_us_median": 150.0, "tick_us_p99": 300.0, "samples": 3000.0,
            "interleaved_rounds": 60.0, "weighted_qp_us_median": 30.0,
            "ratio_pink_over_weighted_qp": 5.0, "trace_line_wdls_us_median": 50.0,
            "ratio_pink_over_trace_line_wdls": 3.0}
    alone = {"tick_us_median": 31.0, "tick_us_p99": 60.0, "samples": 3000.0}
    table = format_benchmarks(
        {"cases": {"panda_frame/weighted_qp": alone, "panda_frame/pink": pink}}
    ).splitlines()
    assert len(table) == 4
    assert table[-1].startswith("interleaved: panda_frame/pink's median and p99, "
                                "weighted_qp_us_median and ratio_pink_over_weighted_qp, "
                                "trace_line_wdls_us_median and ratio_pink_over_trace_line_wdls "
                                "come from 60 round-robin rounds")
    assert "interleaved" not in format_benchmarks({"cases": {"a/b": alone}})
