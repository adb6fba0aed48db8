"""The benchmark applications: the N-Panda scale family builds, converges and solves."""

from __future__ import annotations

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


def test_pink_is_measured_in_turns_with_the_other_tick() -> None:
    """With ``against``, pink's rounds of 50 steps alternate with the other tick's rounds,
    and the ratio is that of the two medians over all rounds."""
    benchmarking = pytest.importorskip("studio.solvers.benchmarking")
    backend = benchmarking.pink_backend()
    if backend is None:
        pytest.skip("pink (the bench extra) is not installed")
    order: list[tuple[str, int]] = []
    run_pink = benchmarking.PinkStepper.run

    def pink_run(self: object, ticks: int) -> np.ndarray:
        order.append(("pink", ticks))
        samples: np.ndarray = run_pink(self, ticks)
        return samples

    def other(ticks: int) -> np.ndarray:
        order.append(("other", ticks))
        return np.full(ticks, 2.0)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(benchmarking.PinkStepper, "run", pink_run)
        entry = benchmarking.time_pink(backend, ticks=150, warmup=20, against=("other", other))
    rounds = benchmarking.ROUND_TICKS
    assert order == [("pink", 20), ("other", 20)] + [("pink", rounds), ("other", rounds)] * 3
    assert entry["samples"] == 150
    assert entry["other_us_median"] == 2.0
    assert entry["ratio_pink_over_other"] == entry["tick_us_median"] / 2.0
