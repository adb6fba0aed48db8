"""An extended Kalman filter on the uncertainty coordinates ``χu`` (numpy only).

State ``x``: per coordinate its value (``constant``) or its value and rate
(``constant_velocity``), stacked in the order of the coordinates. Process models per
coordinate over a tick ``dt``:

* ``constant``: ``χ ← χ``, ``Q = σp² dt`` (a random walk; ``σp = 0``: fixed);
* ``constant_velocity``: ``[χ; χ̇] ← [1 dt; 0 1] [χ; χ̇]``,
  ``Q = σp² [dt³/3 dt²/2; dt²/2 dt]`` (white acceleration noise).

Measurements are scalar (one laser distance): ``z = h(x) + v``, ``v ~ N(0, R)``, linearised
as ``h(x) ≈ h(x̂) + Hx (x − x̂)`` with the row ``Hx`` of ``∂h/∂χu`` (rates do not enter).
The correction is the Joseph form, so that ``P`` stays symmetric positive definite:
``K = P Hxᵀ / S``, ``S = Hx P Hxᵀ + R``, ``x ← x + K ν``,
``P ← (I − K Hx) P (I − K Hx)ᵀ + K R Kᵀ``.
The matrices are preallocated; a tick allocates only small temporaries.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.spatial import FloatArray


class ExtendedKalmanFilter:
    """EKF over the stacked uncertainty coordinates (see the module docstring).

    Attributes:
        x: the state (values and rates), ``P`` its covariance.
        estimate: ``χ̂u`` (nu,), refreshed after each predict/correct (a buffer).
        rates: ``χ̂̇u`` (nu,), zero for ``constant`` coordinates (a buffer).
        has_rates: whether any coordinate has a ``constant_velocity`` model.
    """

    def __init__(self, coordinates: Sequence[UncertaintyCoordinate]) -> None:
        self.coordinates = list(coordinates)
        nu = len(self.coordinates)
        self.n_uncertain = nu
        positions: list[int] = []
        velocities: list[int] = []
        index = 0
        for coordinate in self.coordinates:
            positions.append(index)
            velocities.append(index + 1 if coordinate.state_size == 2 else -1)
            index += coordinate.state_size
        ns = index
        self.n_state = ns
        self._pos = np.array(positions, dtype=int)
        self._vel_mask = np.array([v >= 0 for v in velocities])
        self._vel = np.array([v for v in velocities if v >= 0], dtype=int)
        self.has_rates = bool(self._vel_mask.any())
        self.x: FloatArray = np.zeros(ns)
        self.P: FloatArray = np.zeros((ns, ns))
        for coordinate, p, v in zip(self.coordinates, positions, velocities, strict=True):
            self.x[p] = coordinate.initial
            self.P[p, p] = coordinate.sigma**2
            if v >= 0:
                self.x[v] = coordinate.velocity
                self.P[v, v] = coordinate.velocity_sigma**2
        self.estimate: FloatArray = np.zeros(nu)
        self.rates: FloatArray = np.zeros(nu)
        self._dt = -1.0
        self.F: FloatArray = np.eye(ns)
        self.Q: FloatArray = np.zeros((ns, ns))
        self._FP: FloatArray = np.zeros((ns, ns))
        self._Hx: FloatArray = np.zeros(ns)
        self._PHt: FloatArray = np.zeros(ns)
        self._IKH: FloatArray = np.eye(ns)
        self._tmp: FloatArray = np.zeros((ns, ns))
        self._eye = np.eye(ns)
        self.refresh()

    # ---------------------------------------------------------------------------- views
    def refresh(self) -> None:
        """Update ``estimate`` and ``rates`` from the state ``x`` (after ``x`` changed)."""
        self.estimate[:] = self.x[self._pos]
        if self.has_rates:
            self.rates[self._vel_mask] = self.x[self._vel]

    def sigma(self) -> FloatArray:
        """Standard deviations of ``χ̂u`` (nu,)."""
        diagonal = self.P.diagonal()[self._pos]
        sigma: FloatArray = np.sqrt(np.maximum(diagonal, 0.0))
        return sigma

    def covariance(self) -> FloatArray:
        """Covariance of ``χ̂u`` (nu × nu)."""
        covariance: FloatArray = self.P[np.ix_(self._pos, self._pos)].copy()
        return covariance

    # ------------------------------------------------------------------------- process
    def _set_dt(self, dt: float) -> None:
        self._dt = dt
        F, Q = self.F, self.Q
        F[:] = self._eye
        Q[:] = 0.0
        for coordinate, p in zip(self.coordinates, self._pos, strict=True):
            q2 = coordinate.process_noise**2
            if coordinate.state_size == 2:
                F[p, p + 1] = dt
                Q[p, p] = q2 * dt**3 / 3.0
                Q[p, p + 1] = Q[p + 1, p] = q2 * dt**2 / 2.0
                Q[p + 1, p + 1] = q2 * dt
            else:
                Q[p, p] = q2 * dt

    def predict(self, dt: float) -> None:
        """The process model over ``dt`` [s]: ``x ← F x``, ``P ← F P Fᵀ + Q``."""
        if dt != self._dt:
            self._set_dt(dt)
        if self.has_rates:
            np.matmul(self.F, self.x, out=self._PHt)
            self.x[:] = self._PHt
            np.matmul(self.F, self.P, out=self._FP)
            np.matmul(self._FP, self.F.T, out=self.P)
        self.P += self.Q
        self.refresh()

    # ---------------------------------------------------------------------- correction
    def innovation_variance(self, jacobian_u: FloatArray, variance: float) -> float:
        """``S = Hx P Hxᵀ + R`` for ``∂h/∂χu = jacobian_u`` (nu,) and ``R = variance``."""
        Hx = self._Hx
        Hx[:] = 0.0
        Hx[self._pos] = jacobian_u
        np.matmul(self.P, Hx, out=self._PHt)
        return float(Hx @ self._PHt) + variance

    def correct(self, innovation: float, jacobian_u: FloatArray, variance: float) -> float:
        """Correct with one scalar measurement: ``ν = z − h(x̂)``, ``∂h/∂χu``, ``R``.

        Returns:
            The innovation variance ``S``.
        """
        if not (math.isfinite(innovation) and np.all(np.isfinite(jacobian_u))):
            raise ValueError("EKF correction with a non-finite innovation or Jacobian")
        S = self.innovation_variance(jacobian_u, variance)
        K = self._PHt / S
        self.x += K * innovation
        IKH = self._IKH
        np.outer(K, self._Hx, out=IKH)
        np.subtract(self._eye, IKH, out=IKH)
        np.matmul(IKH, self.P, out=self._tmp)
        np.matmul(self._tmp, IKH.T, out=self.P)
        self.P += variance * np.outer(K, K)
        self.refresh()
        return S
