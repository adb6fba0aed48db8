"""Every script in examples/ runs (as a user would run it, in its own process, with a short
``--duration``) and prints the figures its docstring promises: errors below a bound, the
lower priority giving way exactly in the conflicting direction, the estimate at the truth.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from studio.tasks.trajectories import Line

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
NUMBER = r"([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)"


def run_example(name: str, duration: float) -> str:
    """Run ``examples/<name>`` with ``--duration`` and return what it printed."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    completed = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--duration", str(duration)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, check=False,
    )
    assert completed.returncode == 0, completed.stderr
    return completed.stdout


def figure(text: str, label: str, index: int = 0) -> float:
    """The ``index``-th number after ``label:`` on the first line that starts with it."""
    for line in text.splitlines():
        if line.strip().startswith(f"{label}:"):
            numbers = re.findall(NUMBER, line.strip()[len(label) + 1:])
            return float(numbers[index])
    raise AssertionError(f"no line {label!r} in:\n{text}")


def sections(text: str) -> list[str]:
    """The output split at its ``--- title`` lines (one part per run in the example)."""
    return ("\n" + text).split("\n--- ")[1:]


def test_examples_are_listed_in_their_readme() -> None:
    scripts = sorted(path.name for path in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert len(scripts) == 6
    readme = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    for script in scripts:
        assert script in readme, f"{script} is not in examples/README.md"
        assert '"""' in (EXAMPLES / script).read_text(encoding="utf-8")[:10], script


def test_01_trace_line() -> None:
    out = run_example("01_trace_line.py", 2.0)
    assert figure(out, "max error after the start") < 1e-4
    assert figure(out, "final error") < 1e-4
    # the tool's world y follows the line's y (the table centre seen from the tool)
    line = Line([-0.15], [0.15], speed=0.1, repeat="back_and_forth")
    assert figure(out, "tool y travelled", 0) == pytest.approx(-0.15, abs=1e-3)
    assert figure(out, "tool y travelled", 1) == pytest.approx(line.sample(2.0)[0][0], abs=1e-3)
    assert figure(out, "tool height above the table", 0) == pytest.approx(0.05, abs=1e-4)
    assert figure(out, "tool height above the table", 1) == pytest.approx(0.05, abs=1e-4)
    # the Python configuration is the project file's, tick for tick
    assert figure(out, "project file vs Python, max joint difference") < 1e-12


def test_02_weighted_qp_limits_range() -> None:
    out = run_example("02_weighted_qp_limits_range.py", 2.0)
    free, limited = sections(out)
    for part in (free, limited):
        assert abs(figure(part, "reach error x")) < 1e-3
        assert abs(figure(part, "reach error y")) < 1e-3
        # the goal is 2 cm into the table: the range holds the tool at 4 cm, z gives way
        assert figure(part, "reach error z") == pytest.approx(-0.06, abs=2e-4)
        assert figure(part, "tool height min") > 0.04 - 1e-4
        assert figure(part, "final tool height") == pytest.approx(0.04, abs=1e-4)
    # unlimited, the base joint turns past 0.15 rad; limited, it stops at 0.15 − margin
    assert figure(free, "joint1 max") > 0.25
    assert figure(limited, "joint1 max") == pytest.approx(0.13, abs=1e-4)
    # and the redundant arm makes up for it with joint 3
    assert figure(limited, "joint3 travel") > figure(free, "joint3 travel") + 0.1


def level_rows(part: str) -> dict[str, tuple[float, float, float]]:
    """``row label -> (desired, achieved, residual)`` of example 03's table."""
    rows: dict[str, tuple[float, float, float]] = {}
    for line in part.splitlines():
        match = re.match(rf"\s*(CC_\w+\.\w+)\s+{NUMBER}\s+{NUMBER}\s+{NUMBER}\s*$", line)
        if match:
            desired, achieved, residual = (float(match.group(i)) for i in (2, 3, 4))
            rows[match.group(1)] = (desired, achieved, residual)
    return rows


def test_03_two_priorities_null_space() -> None:
    out = run_example("03_two_priorities_null_space.py", 2.0)
    parts = dict(zip(("wdls", "cascade_qp"), sections(out), strict=True))
    for solver, part in parts.items():
        assert part.startswith(f"solver {solver}")
        rows = level_rows(part)
        assert set(rows) == {"CC_Height.z", "CC_Reach.x", "CC_Reach.y", "CC_Reach.z"}
        # priority 1 is met
        assert abs(rows["CC_Height.z"][2]) < 1e-6
        assert figure(part, "tool height") == pytest.approx(0.10, abs=1e-4)
        # priority 2's z row is priority 1's row: it achieves what priority 1 achieves
        # (about 0), so its residual is everything it asks: kp · max_error = 0.4 m/s
        desired_z, achieved_z, residual_z = rows["CC_Reach.z"]
        assert achieved_z == pytest.approx(rows["CC_Height.z"][1], abs=1e-9)
        assert abs(achieved_z) < 1e-3
        assert residual_z == pytest.approx(-0.4, abs=1e-3)
        assert residual_z == pytest.approx(desired_z - achieved_z, abs=1e-6)
        assert figure(part, "CC_Reach error x, y, z", 2) == pytest.approx(-0.1, abs=1e-3)
        # ... while x and y are reached
        assert abs(figure(part, "CC_Reach error x, y, z", 0)) < 1e-3
        assert abs(figure(part, "CC_Reach error x, y, z", 1)) < 1e-3
    # the strict hierarchy gives way exactly in z and nowhere else
    cascade = level_rows(parts["cascade_qp"])
    for row in ("CC_Reach.x", "CC_Reach.y"):
        assert abs(cascade[row][2]) < 1e-6
    assert abs(cascade["CC_Reach.z"][2]) > 1e5 * max(abs(cascade["CC_Reach.x"][2]), 1e-12)
    # WDLS damps the whole level (its z direction is singular): x and y get most, not all
    wdls = level_rows(parts["wdls"])
    for row in ("CC_Reach.x", "CC_Reach.y"):
        desired, _achieved, residual = wdls[row]
        assert abs(residual) <= 0.25 * abs(desired) + 1e-7
        assert abs(residual) < 1e-3


def test_04_skills_from_python() -> None:
    out = run_example("04_skills_from_python.py", 3.0)
    # e_go at 20 % and e_pause at 70 % of 3 s: handled by the step at exactly that time
    changes = re.findall(r"t = (\S+) s\s+(\S+)\s+on (\S+)\s+-> (\S+)", out)
    assert [(float(t), m, e, s) for t, m, e, s in changes] == [
        (0.6, "itasc", "e_go", "Tracing"),
        (0.6, "TraceLine", "e_trace", "Tracing"),
        (2.1, "itasc", "e_pause", "Paused"),
        (2.1, "TraceLine", "e_hold", "Holding"),
    ]
    assert [figure(out, "Call action ran at", i) for i in (0, 1)] == [0.6, 2.1]
    monitor = re.search(r"t = (\S+) s\s+e_onTrack\s+from monitor:on_track", out)
    assert monitor is not None
    assert 0.8 - 1e-9 <= float(monitor.group(1)) < 2.1  # ≥ 0.2 s after tracing started
    # the tool stood still until e_go, followed the line for 1.5 s, stopped at e_pause
    assert figure(out, "tool moved before e_go") < 1e-6
    expected = Line([-0.15], [0.15], speed=0.1).sample(1.5)[0][0] + 0.15
    assert figure(out, "tool moved while tracing") == pytest.approx(expected, abs=1e-3)
    assert figure(out, "tool moved after e_pause") < 1e-3
    assert figure(out, "tool speed at the end") < 1e-4
    assert figure(out, "CC_TraceLine weight at the end") == 1.0
    assert "itasc:Paused" in out and "TraceLine:Holding" in out


def test_05_uncertain_object_laser() -> None:
    out = run_example("05_uncertain_object_laser.py", 3.0)
    truth = (figure(out, "truth", 0), figure(out, "truth", 1))
    assert truth == (10.0, 28.0)
    rows = [
        tuple(float(value) for value in match)
        for match in re.findall(rf"^\s*{NUMBER}\s+{NUMBER}\s+{NUMBER}\s+{NUMBER}\s+{NUMBER}\s*$",
                                out, flags=re.MULTILINE)
    ]
    assert [row[0] for row in rows] == [0.02, 0.1, 0.3, 1.0, 2.0, 3.0]
    errors = [math.hypot(row[1] - truth[0], row[2] - truth[1]) for row in rows]
    assert errors[-1] < 0.1 * errors[0]  # converging ...
    assert rows[-1][3] < 0.1 * rows[0][3] and rows[-1][4] < 0.1 * rows[0][4]  # ... and sure
    assert figure(out, "initial estimate error") == pytest.approx(math.hypot(*truth), abs=1e-2)
    assert abs(figure(out, "final estimate error x")) < 1.0  # [mm], from 10 mm
    assert abs(figure(out, "final estimate error y")) < 2.0  # [mm], from 28 mm
    # the beam is 0.30 m long to the believed barrel: on the true one only once it's found
    assert abs(figure(out, "true beam length, first 0.1 s") - 0.30) > 0.003
    assert figure(out, "true beam length, last 0.5 s") == pytest.approx(0.30, abs=0.0015)
    used, readings = figure(out, "readings used", 0), figure(out, "readings used", 1)
    assert readings == 300 and used >= 0.9 * readings


def test_06_custom_vkc() -> None:
    out = run_example("06_custom_vkc.py", 3.0)
    assert figure(out, "rank of Jf at generic coordinates") == 6
    # the custom chain's coordinates are the tool's polar coordinates in the tilted frame
    assert figure(out, "largest |chi_f - measured| (theta, r, h)") < 1e-8
    assert figure(out, "loop closure residual") < 1e-9
    expected = Line([0.0], [math.pi], 0.5).sample(3.0)[0][0]
    assert figure(out, "theta swept") == pytest.approx(expected, abs=0.01)
    for index in (0, 1):
        assert figure(out, "radius after 1 s", index) == pytest.approx(0.12, abs=1e-4)
        assert figure(out, "height after 1 s", index) == pytest.approx(0.06, abs=1e-4)
    assert figure(out, "angle between the tool axis and the plane's normal") < 0.01
