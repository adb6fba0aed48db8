"""Tests for :mod:`studio.skills.expressions`: the safe condition language."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from studio.skills.expressions import ExpressionError, parse_condition


@dataclass
class Env:
    values: dict[tuple[str, str], float] = field(default_factory=dict)
    time: float = 0.0
    time_in_state: float = 0.0

    def signal(self, kind: str, name: str) -> float:
        return self.values[(kind, name)]


def test_comparisons_and_logic() -> None:
    env = Env({("error", "CC_x"): 0.0005, ("feature", "VKC_a.d"): 0.4}, time=3.0)
    assert parse_condition("error(CC_x) < 0.001").evaluate(env)
    assert not parse_condition("error(CC_x) >= 1e-3").evaluate(env)
    assert parse_condition("feature(VKC_a.d) > 0.3 and not time < 2").evaluate(env)
    assert parse_condition("false or abs(-2 * feature(VKC_a.d) + 0.5) > 0.29").evaluate(env)
    assert parse_condition("(time - 1) / 2 == 1").evaluate(env)


def test_signal_refs_are_collected_with_offsets() -> None:
    condition = parse_condition("error(CC_x.z) < 1 and joint(Robot.panda_joint1) > 1.0")
    refs = [(r.kind, r.name, r.offset) for r in condition.refs]
    assert refs == [("error", "CC_x.z", 6), ("joint", "Robot.panda_joint1", 28)]


def test_for_duration_only_when_allowed() -> None:
    assert parse_condition("time_in_state > 3 for 0.5 s", allow_for=True).duration == 0.5
    assert parse_condition("time > 3 for 250 ms", allow_for=True).duration == 0.25
    with pytest.raises(ExpressionError, match="only allowed in monitors") as info:
        parse_condition("time > 3 for 0.5 s")
    assert info.value.offset == 9


@pytest.mark.parametrize(
    ("text", "offset", "message"),
    [
        ("error(CC_x) <", 13, "expected a number"),
        ("error(CC_x) < 0.001 0.3", 20, "unexpected '0.3'"),
        ("errors(CC_x) < 1", 0, "unknown name 'errors'"),
        ("error(CC_x)", 0, "is a number, not a condition"),
        ("1 < 2 < 3", 6, "chained comparisons"),
        ("error(CC_x) < 1 and 3", 20, "'and' needs a condition"),
        ("time > $", 7, "unexpected character"),
        ("error() < 1", 6, "expected a name"),
    ],
)
def test_errors_have_offsets(text: str, offset: int, message: str) -> None:
    with pytest.raises(ExpressionError, match=message) as info:
        parse_condition(text)
    assert info.value.offset == offset


@pytest.mark.parametrize(
    "text",
    ["__import__('os').system('true')", "open('x') == 1", "time.__class__ > 1", "lambda: 1"],
)
def test_python_is_never_evaluated(text: str) -> None:
    with pytest.raises(ExpressionError):
        parse_condition(text)
