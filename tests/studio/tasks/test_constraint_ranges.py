"""Range outputs of constraint-controllers: ``ymin ≤ y ≤ ymax`` as velocity bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studio.tasks.constraint import ConstraintController

JOINTS = ["Robot.j1", "Robot.j2", "Robot.j3"]


def joint_cc(
    ranges: dict[str, tuple[float | None, float | None]],
    *,
    outputs: tuple[str, ...] = ("j1", "j2", "j3"),
    kp: float | list[float] = 4.0,
    angular: tuple[float, ...] = (0.0, 0.0, 0.0),
    max_error: float | None = None,
) -> ConstraintController:
    return ConstraintController(
        "CC",
        priority=1,
        vkc=None,
        outputs=list(outputs),
        joint_names=JOINTS,
        joint_angular=np.array(angular),
        kp=kp,
        active=True,
        ranges=ranges,
        max_error=max_error,
    )


def test_velocity_bounds_follow_k_times_the_distance_to_the_range() -> None:
    cc = joint_cc({"j1": (0.2, 0.3), "j3": (None, 0.5)}, kp=[4.0, 1.0, 2.0])
    assert cc.kinds == ["range", "equality", "range"]
    assert cc.has_ranges
    q = np.array([0.25, 7.0, 0.9])
    cc.update(0.0, q)
    assert cc.ydot_min[0] == pytest.approx(4.0 * (0.2 - 0.25))
    assert cc.ydot_max[0] == pytest.approx(4.0 * (0.3 - 0.25))
    assert cc.ydot_min[2] == -math.inf  # open side
    assert cc.ydot_max[2] == pytest.approx(2.0 * (0.5 - 0.9))
    # the equality output has no bounds and tracks its (held) value
    assert cc.ydot_min[1] == -math.inf and cc.ydot_max[1] == math.inf
    assert cc.ydot_desired[1] == pytest.approx(0.0)


def test_error_is_zero_inside_and_the_distance_outside() -> None:
    cc = joint_cc({"j1": (0.2, 0.3), "j2": (-1.0, None)}, outputs=("j1", "j2"))
    cc.update(0.0, np.array([0.25, 3.0, 0.0]))
    np.testing.assert_allclose(cc.error, [0.0, 0.0])
    np.testing.assert_allclose(cc.ydot_desired, [0.0, 0.0])
    cc.update(0.0, np.array([0.1, -1.5, 0.0]))  # below both ranges
    np.testing.assert_allclose(cc.error, [0.1, 0.5])
    np.testing.assert_allclose(cc.yd, [0.2, -1.0])
    cc.update(0.0, np.array([0.42, -1.5, 0.0]))  # above the first range
    np.testing.assert_allclose(cc.error, [-0.12, 0.5])
    # the equality fallback (solvers without inequalities): ẏ°d = clip(0, ẏmin, ẏmax)
    np.testing.assert_allclose(cc.ydot_desired, np.clip(0.0, cc.ydot_min, cc.ydot_max))
    np.testing.assert_allclose(cc.ydot_desired, [4.0 * -0.12, 4.0 * 0.5])


def test_max_error_limits_what_the_bounds_ask_for() -> None:
    cc = joint_cc({"j1": (0.2, 0.3)}, outputs=("j1",), max_error=0.05)
    cc.update(0.0, np.array([1.0, 0.0, 0.0]))
    assert cc.ydot_max[0] == pytest.approx(4.0 * -0.05)
    assert cc.ydot_min[0] == pytest.approx(4.0 * (0.2 - 1.0))
    assert cc.error[0] == pytest.approx(-0.7)  # the error itself is not clipped


def test_an_angular_range_ignores_whole_turns() -> None:
    cc = joint_cc({"j1": (-0.5, 0.5)}, outputs=("j1",), angular=(1.0, 0.0, 0.0))
    cc.update(0.0, np.array([0.2 + 2 * math.pi, 0.0, 0.0]))
    assert cc.error[0] == pytest.approx(0.0, abs=1e-12)
    assert cc.ydot_max[0] == pytest.approx(4.0 * 0.3)
    cc.update(0.0, np.array([0.7 - 4 * math.pi, 0.0, 0.0]))
    assert cc.error[0] == pytest.approx(-0.2)


def test_an_equality_only_cc_has_no_ranges() -> None:
    cc = joint_cc({})
    assert not cc.has_ranges
    assert cc.kinds == ["equality"] * 3


@pytest.mark.parametrize(
    ("ranges", "kp", "message"),
    [
        ({"j1": (0.3, 0.2)}, 1.0, "ymin 0.3 > ymax 0.2"),
        ({"j9": (0.0, 1.0)}, 1.0, "range for unknown output 'j9'"),
        ({"j1": (None, None)}, 1.0, "open on both sides"),
        ({"j1": (math.nan, 1.0)}, 1.0, "invalid"),
        ({"j1": (0.0, 1.0)}, 0.0, "needs a gain kp > 0"),
    ],
)
def test_invalid_ranges_are_rejected(
    ranges: dict[str, tuple[float | None, float | None]], kp: float, message: str
) -> None:
    with pytest.raises(ValueError, match="CC 'CC'") as raised:
        joint_cc(ranges, kp=kp)
    assert message in str(raised.value)


def test_the_bounds_are_the_bits_of_the_per_side_rule() -> None:
    """The velocity bounds are, to the bit, ``K (ymin − y)`` and ``K (ymax − y)`` (the
    distance clipped by ``max_error``; ±inf on open sides), whatever the tick's code does
    to compute them in fewer calls."""
    rng = np.random.default_rng(3)
    ranges = {"j1": (0.2, 0.3), "j2": (None, 0.5), "j3": (-0.4, None)}
    for max_error in (None, 0.05):
        cc = joint_cc(ranges, kp=[4.0, 1.5, 2.5], max_error=max_error)
        ymin = np.array([0.2, 0.0, -0.4])
        ymax = np.array([0.3, 0.5, 0.0])
        kp = np.array([4.0, 1.5, 2.5])
        for _ in range(200):
            q = rng.uniform(-1.0, 1.0, 3)
            cc.update(0.0, q)
            low, high = ymin - q, ymax - q
            if max_error is not None:
                low, high = np.minimum(low, max_error), np.maximum(high, -max_error)
            expected_min = np.where([False, True, False], -np.inf, kp * low)
            expected_max = np.where([False, False, True], np.inf, kp * high)
            assert np.array_equal(cc.ydot_min, expected_min)
            assert np.array_equal(cc.ydot_max, expected_max)
