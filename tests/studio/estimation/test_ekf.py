"""The EKF on a barrel's uncertain x, y from a laser distance sensor that sweeps its beam:
convergence without noise, consistency with noise, dropouts and misses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from estimation_helpers import laser_pose, make_estimator

from studio.estimation.ekf import ExtendedKalmanFilter
from studio.estimation.uncertainty import UncertaintyCoordinate

DT = 0.002  # 500 Hz ticks; the sensor reads at 100 Hz


def _sweep(t: float) -> float:
    """The beam's angle about the barrel's axis: ±0.8 rad, period 2.5 s."""
    return 0.8 * math.sin(2 * math.pi * t / 2.5)


def _run(estimator, laser, duration: float):  # type: ignore[no-untyped-def]
    """Tick the estimator with the sweeping laser; (t, error, sigma) at each reading used."""
    times, errors, sigmas = [], [], []
    stats = estimator.statistics["laser"]
    for step in range(round(duration / DT)):
        t = step * DT
        laser.T_world_frame = laser_pose(_sweep(t))
        used = stats.used
        estimator.step(t, DT)
        assert np.all(np.isfinite(estimator.estimate))
        if stats.used > used:
            times.append(t)
            errors.append(estimator.estimate - estimator.truth())
            sigmas.append(estimator.ekf.sigma())
    return np.array(times), np.array(errors), np.array(sigmas)


@pytest.mark.parametrize("relinearize_every", [10, 0], ids=["batch", "ekf_only"])
def test_noise_free_readings_converge_to_the_truth_within_5_s(relinearize_every: int) -> None:
    estimator, laser = make_estimator(truth=(0.01, 0.028), noise=0.0)
    estimator.relinearize_every = relinearize_every
    _, errors, _ = _run(estimator, laser, 5.0)
    assert np.abs(errors[0]).max() > 0.005  # it starts ~3 cm off
    assert np.abs(errors[-1]).max() < 0.5e-3
    # and the estimate moved the frames on the barrel: the nominal pose is untouched
    obj = estimator.objects[0]
    np.testing.assert_allclose(obj.obj.T_world_base.translation, [0.95, -0.5, 0.0])
    np.testing.assert_allclose(
        obj.frames[0].T_world_frame.translation[:2],
        np.array([0.95, -0.5]) + estimator.estimate, atol=1e-12,
    )


@pytest.mark.parametrize("relinearize_every", [10, 0], ids=["batch", "ekf_only"])
def test_with_1mm_noise_the_estimate_stays_within_3_sigma(relinearize_every: int) -> None:
    """Consistency (seeded): |error| ≤ 3σ at ≥ 99 % of the readings, per coordinate, and the
    normalised estimation error squared averages within the chi-square bounds."""
    estimator, laser = make_estimator(truth=(0.01, 0.028), noise=0.001, seed=11)
    estimator.relinearize_every = relinearize_every
    times, errors, sigmas = _run(estimator, laser, 40.0)
    assert len(times) > 3900
    inside = np.abs(errors) <= 3 * sigmas
    assert inside.mean(axis=0).min() >= 0.99
    # NEES with the full covariance at the end, and its average over the last 30 s
    # with the marginal variances (2 dof): E = 2; the 99 % bounds of the mean of N
    # correlated samples are loose, [1, 3.5] is far from an inconsistent filter (≫ 10)
    late = times > 10.0
    nees = np.sum((errors[late] / sigmas[late]) ** 2, axis=1)
    assert 0.5 < nees.mean() < 3.5
    assert estimator.ekf.sigma().max() < 5e-4


def test_dropouts_and_misses_are_counted_without_nan() -> None:
    estimator, laser = make_estimator(noise=0.001, dropout=0.3, seed=5)
    stats = estimator.statistics["laser"]
    before = estimator.estimate.copy()
    for step in range(500):  # 1 s: the beam points away from the barrel (misses)
        t = step * DT
        laser.T_world_frame = laser_pose(0.0)  # beam along +x ...
        laser.T_world_frame.translation = np.array([0.0, 3.0, 0.5])  # ... far beside it
        estimator.step(t, DT)
    assert stats.readings == 100
    assert stats.dropouts + stats.misses == 100 and stats.used == 0
    assert 15 <= stats.dropouts <= 45 and stats.misses > 50
    np.testing.assert_array_equal(estimator.estimate, before)
    assert np.all(np.isfinite(estimator.ekf.P))
    _run(estimator, laser, 3.0)
    report = estimator.measurement_report()["laser"]
    assert report["used"] > 100 and report["dropouts"] > 40
    assert all(np.isfinite(v) for v in estimator.series_row())


def test_constant_velocity_process_model_predicts() -> None:
    ekf = ExtendedKalmanFilter(
        [UncertaintyCoordinate("x", "x", initial=0.1, sigma=0.01, process="constant_velocity",
                               process_noise=0.1, velocity=0.5, velocity_sigma=0.02),
         UncertaintyCoordinate("y", "y", initial=0.0, sigma=0.01, process_noise=0.01)]
    )
    for _ in range(100):
        ekf.predict(0.01)
    assert ekf.estimate == pytest.approx([0.6, 0.0])
    assert ekf.rates == pytest.approx([0.5, 0.0])
    # P: position variance grows with the velocity's (0.02 · 1 s)² plus the noise terms
    expected_x = 0.01**2 + 0.02**2 * 1.0 + 0.1**2 / 3
    assert ekf.P[0, 0] == pytest.approx(expected_x, rel=1e-9)
    assert ekf.P[2, 2] == pytest.approx(0.01**2 + 0.01**2 * 1.0, rel=1e-9)
    # a direct measurement of x corrects x (and its rate through the correlation)
    ekf.correct(0.01, np.array([1.0, 0.0]), 1e-6)
    assert ekf.estimate[0] > 0.6 and ekf.rates[0] > 0.5
    np.testing.assert_allclose(ekf.P, ekf.P.T, atol=1e-15)
