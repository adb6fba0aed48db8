"""The contract every iTaSC priority solver fulfils."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

from studio.solvers.levels import FloatArray, PriorityLevel


class PrioritySolver(ABC):
    """Turns priority levels into joint velocities ``q̇d``.

    ``levels[0]`` has the highest priority. ``wq`` is the diagonal of the joint weight matrix
    ``Wq`` (a cost weight: larger means the joint is used less; default all ones). ``lower``
    and ``upper`` are joint-velocity bounds [rad/s or m/s]; a solver that cannot honour them
    says so through :attr:`supports_bounds`.
    """

    #: Name used in project files and on the command line (``wdls``, ``weighted_qp``, ...).
    name: str = ""
    #: Whether ``lower``/``upper`` are enforced by :meth:`solve`.
    supports_bounds: bool = False
    #: Whether inequality rows are kept exactly (collision pairs need it: the QP solvers).
    supports_distance_constraints: bool = False

    @abstractmethod
    def solve(
        self,
        levels: Sequence[PriorityLevel],
        *,
        wq: FloatArray | None = None,
        lower: FloatArray | None = None,
        upper: FloatArray | None = None,
    ) -> FloatArray:
        """Return the joint velocities ``q̇`` (n,) for the stacked joints of all robots."""
