"""The PNG of a sweep: the objective against each parameter (matplotlib, Agg backend).

One panel per parameter, a dot per successful run; a parameter swept on a log range gets a
log axis, a non-numeric one (``solver.type``) its values as categories.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

from studio.sweep.plan import SweepPlan
from studio.sweep.results import ResultRow

__all__ = ["plot_objective"]


def plot_objective(plan: SweepPlan, rows: list[ResultRow], path: Path, title: str) -> bool:
    """Draw the plot into ``path``; False (nothing written) without a successful run."""
    good = [row for row in rows if row.ok]
    if not good:
        return False
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    count = len(plan.parameters)
    figure, axes = plt.subplots(1, count, figsize=(max(5.0, 4.2 * count), 3.9), squeeze=False)
    objective = [row.objective for row in good]
    for axis, parameter in zip(axes[0], plan.parameters, strict=True):
        values = [row.params[parameter.name] for row in good]
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        if numeric:
            axis.scatter([float(v) for v in values], objective, s=18, color="#2a6fdb")
            if parameter.values.text.strip().endswith(":log"):
                axis.set_xscale("log")
        else:
            labels = sorted({str(v) for v in values})
            axis.scatter([labels.index(str(v)) for v in values], objective, s=18, color="#2a6fdb")
            axis.set_xticks(range(len(labels)), labels)
        best = min(good, key=lambda row: row.objective)
        axis.scatter([best.params[parameter.name]] if numeric else
                     [sorted({str(v) for v in values}).index(str(best.params[parameter.name]))],
                     [best.objective], s=60, facecolors="none", edgecolors="#d62728", label="best")
        axis.set_xlabel(parameter.name)
        axis.set_ylabel("objective")
        low, high = min(objective), max(objective)
        if low > 0 and high / low > 1e3 and math.isfinite(high):
            axis.set_yscale("log")
        axis.grid(alpha=0.3)
    figure.suptitle("\n".join(textwrap.wrap(title, 30 + 40 * count)), fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return True
