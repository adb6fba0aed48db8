"""projects/laser_tracing_uncertain: the barrel is 3 cm off its nominal position; the right
laser's readings correct the estimate and the square ends up on the TRUE barrel.

Two 16 s runs (the square is traced from 6 s to 16 s) are shared by the module: with the
estimation, and with the readings taken but not used (the estimate stays nominal). The
laser spot on the true barrel is computed from the true geometry (the beam intersected
with the true cylinder) and compared with the square's (theta, h) in the TRUE barrel's
axis frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from studio.application import Application
from studio.estimation.measurements import ray_cylinder
from studio.project.io import load_project, open_project
from studio.project.validation import check_spec
from studio.run import RunResult, run_application
from studio.skills.project import load_project_skills

PROJECT = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing_uncertain"
DURATION = 16.0
RADIUS = 0.15
TRUTH = (0.010, 0.028)
CONVERGED_FROM = 10.0  # [s] the error is measured from here to the end of the square
SQUARE_FROM = 6.5  # [s] the square (after the 0.5 s activation ramp)


@dataclass
class Run:
    app: Application
    result: RunResult
    columns: dict[str, int]
    data: np.ndarray

    def __call__(self, name: str) -> np.ndarray:
        return self.data[:, self.columns[name]]


def _run(correcting: bool) -> Run:
    app = open_project(PROJECT)
    assert app.estimator is not None
    app.estimator.correcting = correcting
    supervisor = load_project_skills(PROJECT, app)
    result = run_application(app, DURATION, project_name="u", skills=supervisor,
                             series_rate_hz=100.0)
    columns = {name: i for i, name in enumerate(result.series_header)}
    return Run(app, result, columns, np.array(result.series))


@pytest.fixture(scope="module")
def runs() -> dict[str, Run]:
    return {"estimated": _run(True), "nominal": _run(False)}


def _spot_errors_on_true_barrel(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖square − spot‖ on the true barrel's surface [m]) per recorded tick."""
    app = run.app
    scene = app.scene
    estimator = app.estimator
    assert estimator is not None
    barrel = estimator.objects[0]
    T_true_base = barrel.T_world_true
    T_true_cylinder = T_true_base * barrel.obj.shapes[0].T_base_shape
    axis_frame = scene.frame("barrel_axis")
    T_true_axis = T_true_base * barrel.obj.segments[axis_frame.segment] * axis_frame.T_segment_frame
    laser = scene.frame("laser_right")
    joints = [f"q:{name}" for name in scene.joint_names()]
    t = run("t")
    errors = np.full(len(t), np.nan)
    for i in range(len(t)):
        q = np.array([run(j)[i] for j in joints])
        scene.update(q)
        origin = np.array(laser.T_world_frame.translation)
        direction = np.array(laser.T_world_frame.rotation[:, 2])
        hit = ray_cylinder(origin, direction, T_true_cylinder, RADIUS, 0.45)
        if hit is None:
            continue
        spot = T_true_axis.actInv(origin + hit[0] * direction)
        theta = math.atan2(spot[1], spot[0])
        d_theta = math.remainder(theta - run("CC_LaserOnBarrel:yd:theta")[i], 2 * math.pi)
        d_h = spot[2] - run("CC_LaserOnBarrel:yd:h")[i]
        errors[i] = math.hypot(RADIUS * d_theta, d_h)
    return t, errors


def test_the_estimate_converges_to_the_true_barrel(runs: dict[str, Run]) -> None:
    report = runs["estimated"].result.report
    assert report["finite"] and report["warnings"] == []
    estimation = report["estimation"]
    for name, truth in zip(("Barrel.x", "Barrel.y"), TRUTH, strict=True):
        item = estimation[name]
        assert item["truth"] == pytest.approx(truth)
        assert abs(item["final_estimate"] - truth) < 1e-3
        assert 0 < item["final_sigma"] < 1e-3
        assert abs(item["final_estimate"] - truth) <= 3 * item["final_sigma"]
    counts = report["measurements"]["laser_right_distance"]
    assert counts["readings"] == 1600
    assert counts["used"] > 1400 and counts["dropouts"] > 10 and counts["misses"] == 0
    # the nominal pose is not overwritten: the estimate lives beside it
    app = runs["estimated"].app
    assert app.scene.objects["Barrel"].T_world_base.translation == pytest.approx([0.95, -0.5, 0])
    run = runs["estimated"]
    assert np.all(np.isfinite(run.data))
    assert run("est:Barrel.y")[0] == pytest.approx(0.0, abs=0.03)
    assert run("truth:Barrel.y") == pytest.approx(np.full(len(run.data), TRUTH[1]))
    assert run("sigma:Barrel.y")[-1] < run("sigma:Barrel.y")[0]
    # about consistent over the run: the error within 3σ of the filter's own covariance
    # most of the time (x, observed along the beam, is slightly overconfident: 85 %; the
    # strict consistency test is tests/studio/estimation/test_ekf.py)
    for name, truth in zip(("Barrel.x", "Barrel.y"), TRUTH, strict=True):
        error = np.abs(run(f"est:{name}") - truth)
        assert np.mean(error <= 3 * run(f"sigma:{name}")) >= 0.8
    # without corrections the estimate stays nominal
    nominal = runs["nominal"].result.report["estimation"]
    assert nominal["Barrel.y"]["final_estimate"] == 0.0


def test_the_square_ends_up_on_the_true_barrel(runs: dict[str, Run]) -> None:
    t, estimated = _spot_errors_on_true_barrel(runs["estimated"])
    _, nominal = _spot_errors_on_true_barrel(runs["nominal"])
    late = (t >= CONVERGED_FROM) & (t < DURATION)
    tracing = (t >= SQUARE_FROM) & (t < DURATION)
    assert np.all(np.isfinite(estimated[tracing])) and np.all(np.isfinite(nominal[tracing]))
    rms_estimated = float(np.sqrt(np.mean(estimated[late] ** 2)))
    rms_nominal = float(np.sqrt(np.mean(nominal[late] ** 2)))
    print(f"RMS on the true barrel from {CONVERGED_FROM} s: with estimation "
          f"{rms_estimated * 1e3:.2f} mm, without {rms_nominal * 1e3:.1f} mm")
    assert rms_estimated <= 2e-3
    assert 0.02 <= rms_nominal <= 0.04  # about 3 cm: the barrel's offset


def test_uncertainty_is_validated(tmp_path: Path) -> None:
    spec = load_project(PROJECT)
    assert check_spec(spec, PROJECT) == []
    data = spec.model_dump()
    barrel = next(o for o in data["objects"] if o["name"] == "Barrel")
    barrel["uncertainty"]["truth"] = {"z": 0.1}
    barrel["uncertainty"]["sensors"][0]["frame"] = "nowhere"
    barrel["uncertainty"]["coordinates"].append({"name": "x", "axis": "y"})
    bad = type(spec).model_validate(data)
    messages = " ".join(issue.message for issue in check_spec(bad, PROJECT))
    assert "unknown coordinate 'z'" in messages
    assert "'nowhere'" in messages
    assert "duplicate uncertainty coordinate 'x'" in messages
