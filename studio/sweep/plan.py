"""A sweep's plan: the parameters, their values, and the runs (grid × random draws).

Every run's values are known before the first run starts: lists and ranges form a grid
(the cartesian product, first parameter slowest), distributions are drawn ``samples``
times from one ``numpy.random.default_rng(seed)`` (parameter by parameter, in the order
given), and each grid point runs with each sample. Each value alone and each run's whole
spec are checked against the project schema first (:func:`make_plan`), so a value outside
the schema's bounds stops the sweep before any run.
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from studio.project.schema import ProjectSpec
from studio.sweep.paths import Leaf, ParameterError, ParameterIndex, set_value
from studio.sweep.values import ParameterValues, Scalar, parse_assignment, parse_values

__all__ = ["PlannedRun", "SweepParameter", "SweepPlan", "make_plan"]

#: Most runs one sweep may plan (a typo such as 1:10:100000 is caught before it starts).
MAX_RUNS = 100_000


@dataclass(frozen=True)
class SweepParameter:
    """One ``--param``: the name as given, the leaf it addresses, its values."""

    name: str
    leaf: Leaf
    values: ParameterValues


@dataclass(frozen=True)
class PlannedRun:
    """Run ``index`` of the sweep, with one value per parameter (in the plan's order)."""

    index: int
    values: tuple[Scalar, ...]


@dataclass(frozen=True)
class SweepPlan:
    """The parameters and every run of a sweep."""

    parameters: tuple[SweepParameter, ...]
    runs: tuple[PlannedRun, ...]
    samples: int
    seed: int

    @property
    def names(self) -> list[str]:
        """The parameters' names as given (the columns of results.csv)."""
        return [p.name for p in self.parameters]

    def spec_of(self, base: dict[str, Any], run: PlannedRun) -> dict[str, Any]:
        """A copy of ``base`` (a spec as a dict) with the run's values applied."""
        spec = copy.deepcopy(base)
        for parameter, value in zip(self.parameters, run.values, strict=True):
            set_value(spec, parameter.leaf.path, value)
        return spec

    def values_of(self, run: PlannedRun) -> dict[str, Scalar]:
        """``{parameter name: value}`` of a run."""
        return dict(zip(self.names, run.values, strict=True))

    def describe(self) -> dict[str, Any]:
        """What identifies the plan (saved in DIR/sweep.json, compared by ``--resume``)."""
        return {
            "params": [f"{p.name}={p.values.text}" for p in self.parameters],
            "samples": self.samples,
            "seed": self.seed,
        }


def _schema_problem(spec: dict[str, Any]) -> str | None:
    try:
        ProjectSpec.model_validate(spec)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        return f"{where}: {first['msg']}"
    return None


def _check_values(base: dict[str, Any], parameter: SweepParameter, values: list[Scalar]) -> None:
    for value in dict.fromkeys(values):
        spec = copy.deepcopy(base)
        set_value(spec, parameter.leaf.path, value)
        problem = _schema_problem(spec)
        if problem is not None:
            raise ParameterError(
                f"--param {parameter.name}={parameter.values.text}: the value {value!r} is "
                f"not allowed by the project schema ({problem})"
            )


def make_plan(
    base: dict[str, Any], assignments: list[str], *, samples: int | None = None, seed: int = 0
) -> SweepPlan:
    """Resolve ``NAME=VALUES`` against a spec (as a dict) and list every run.

    Raises:
        ParameterError: an unknown name, malformed or empty values, a value the schema
            refuses, distributions without ``samples`` (or ``samples`` without any).
    """
    if not assignments:
        raise ParameterError("no --param given: say what to vary, e.g. CC_TraceLine.kp=1,3,10")
    index = ParameterIndex(base)
    parameters: list[SweepParameter] = []
    for text in assignments:
        name, values_text = parse_assignment(text)
        leaf = index.resolve(name)
        if any(p.leaf.path == leaf.path for p in parameters):
            raise ParameterError(f"--param {name}: {leaf.name} is given twice")
        parameters.append(SweepParameter(name, leaf, parse_values(name, values_text, leaf.value)))
    random = [p for p in parameters if p.values.distribution is not None]
    if random and not samples:
        raise ParameterError(
            f"{random[0].name} is drawn from {random[0].values.distribution}: give --samples N"
        )
    if samples and not random:
        raise ParameterError("--samples needs a parameter drawn from normal(..) or uniform(..)")
    if samples is not None and samples < 1:
        raise ParameterError(f"--samples must be ≥ 1, got {samples}")
    rng = np.random.default_rng(seed)
    draws: dict[str, list[Scalar]] = {}
    for parameter in random:
        assert parameter.values.distribution is not None and samples
        draws[parameter.name] = list(parameter.values.distribution.draw(rng, samples))
    for parameter in parameters:
        _check_values(base, parameter, draws.get(parameter.name) or list(parameter.values.values))
    grid = [p for p in parameters if p.values.distribution is None]
    n_grid = int(np.prod([len(p.values.values) for p in grid])) if grid else 1
    n_runs = n_grid * (samples or 1)
    if n_runs > MAX_RUNS:
        raise ParameterError(f"{n_runs} runs planned, more than {MAX_RUNS}: fewer values")
    runs: list[PlannedRun] = []
    for point in itertools.product(*(p.values.values for p in grid)):
        fixed = dict(zip((p.name for p in grid), point, strict=True))
        for sample in range(samples or 1):
            values = tuple(
                fixed[p.name] if p.name in fixed else draws[p.name][sample] for p in parameters
            )
            runs.append(PlannedRun(len(runs), values))
    plan = SweepPlan(tuple(parameters), tuple(runs), samples or 0, seed)
    for run in runs:
        problem = _schema_problem(plan.spec_of(base, run))
        if problem is not None:
            raise ParameterError(f"run {run.index} ({plan.values_of(run)}): {problem}")
    return plan
