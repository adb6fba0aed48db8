"""Sweeps and robustness studies: many headless runs of a project on Ray (docs/sweeps.md).

``prepare_sweep`` checks a sweep (parameters, values, objective) before any run,
``RayEngine`` starts or joins Ray, ``run_sweep`` runs and writes the results.
"""

from studio.sweep.paths import ParameterError, ParameterIndex
from studio.sweep.plan import SweepPlan, make_plan
from studio.sweep.runner import SweepProgress, SweepSetup, prepare_sweep, run_sweep

__all__ = [
    "ParameterError",
    "ParameterIndex",
    "SweepPlan",
    "SweepProgress",
    "SweepSetup",
    "make_plan",
    "prepare_sweep",
    "run_sweep",
]
