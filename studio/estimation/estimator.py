"""The estimation step of the tick: process model, simulated readings, EKF corrections.

Each tick, after the robots' forward kinematics (so that the sensors' frames are at the
tick's ``q``) and before the VKCs:

1. prediction: the EKF's process model over ``dt``; the true poses move (simulation);
2. measurement: every sensor due casts its beam against the true geometry;
3. correction: the model ``h`` predicts the beam length from the estimated poses; if the
   predicted beam hits an uncertain object, and the innovation passes the gate
   ``ν² ≤ gate² S``, the EKF corrects ``χ̂u``;
4. the object frames on the uncertain objects move to the estimated poses.

Filter: an EKF with the second-order terms of the measurement model (the Gaussian
second-order filter: ``E[h] ≈ h(x̂) + ½ tr(∇²h P)``, ``S = Hx P Hxᵀ + ½ tr(∇²h P ∇²h P) + R``),
because a beam aimed at the estimated axis sees a lateral offset ``e`` only to second order
(``e² / 2r``). When every coordinate is ``constant`` without process noise, the estimate is
the maximum a posteriori of all readings so far, and every ``relinearize_every`` used
readings the filter re-linearises the whole history (Gauss–Newton on the prior and the
stored beams, vectorised; docs/estimation.md): repeated readings from a beam that does not
move have fully correlated linearisation errors, which a recursive EKF would count as
independent information, and become overconfident.

Counted per sensor: ``readings`` (due), ``used``, ``dropouts``, ``misses`` (the true beam
hit nothing), ``unmatched`` (it hit, but the model predicts no hit on an uncertain object,
e.g. a beam on the table), ``rejected`` (the gate).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from studio.estimation.ekf import ExtendedKalmanFilter
from studio.estimation.measurements import LaserDistanceModel, ray_cylinder_batch
from studio.estimation.uncertainty import UncertainObject
from studio.scene.objects import SceneObject
from studio.sim.sensors import LaserDistanceSensor, TrueGeometry
from studio.spatial import FloatArray

#: innovation gate in standard deviations of S
GATE_SIGMAS = 5.0


@dataclass
class SensorStatistics:
    readings: int = 0
    used: int = 0
    dropouts: int = 0
    misses: int = 0
    unmatched: int = 0
    rejected: int = 0
    #: last reading [m] and its prediction (0 until the first one), and the last status
    last_value: float = 0.0
    last_prediction: float = 0.0
    last_status: str = "idle"
    last_innovation: float = 0.0


#: status codes of the time series' ``<sensor>:status`` column
STATUS_CODES = {"idle": 0, "used": 1, "dropout": 2, "miss": 3, "unmatched": 4, "rejected": 5}


class Estimator:
    """Uncertain objects, their EKF and the simulated sensors (see the module docstring)."""

    def __init__(
        self,
        objects: Sequence[UncertainObject],
        sensors: Sequence[LaserDistanceSensor],
        scene_objects: dict[str, SceneObject],
        *,
        gate_sigmas: float = GATE_SIGMAS,
    ) -> None:
        self.objects = list(objects)
        self.sensors = list(sensors)
        coordinates = [c for obj in self.objects for c in obj.coordinates]
        self.names = [name for obj in self.objects for name in obj.qualified_names]
        self.n_uncertain = len(coordinates)
        self.ekf = ExtendedKalmanFilter(coordinates)
        self.gate_sigmas = gate_sigmas
        #: False: readings are taken and counted but not used (the estimate stays put)
        self.correcting = True
        #: the second-order terms of the measurement model (docs/estimation.md)
        self.second_order = True
        #: re-linearise the history every this many used readings (0: never); only when
        #: every coordinate is constant without process noise
        self.relinearize_every = 10
        self.batch_capable = all(
            c.process == "constant" and c.process_noise == 0.0
            for obj in self.objects
            for c in obj.coordinates
        )
        self._prior = self.ekf.estimate.copy()
        P0 = self.ekf.covariance()
        self._prior_information = np.linalg.pinv(P0) if P0.size else P0
        #: per object: the used beams (origins, directions: N × 3; z, R: N), in buffers
        #: that double when full, and their count
        self._history: dict[str, list[FloatArray]] = {
            obj.name: [np.zeros((256, 3)), np.zeros((256, 3)), np.zeros(256), np.zeros(256)]
            for obj in self.objects
        }
        self._history_count = {obj.name: 0 for obj in self.objects}
        self._used_since = 0
        self.relinearizations = 0
        by_name = {obj.name: obj for obj in self.objects}
        self._by_name = by_name
        self.geometry = TrueGeometry(
            scene_objects, lambda name: by_name[name].T_world_true if name in by_name else None
        )
        self.model = LaserDistanceModel(self.objects, self.n_uncertain)
        self.statistics = {sensor.name: SensorStatistics() for sensor in self.sensors}
        self._estimated_poses: dict[str, pin.SE3] = {
            obj.name: obj.T_world_estimate for obj in self.objects
        }
        self.time = 0.0
        self.apply()

    @property
    def estimate(self) -> FloatArray:
        return self.ekf.estimate

    @property
    def rates(self) -> FloatArray:
        return self.ekf.rates

    @property
    def has_rates(self) -> bool:
        return self.ekf.has_rates

    def truth(self, t: float | None = None) -> FloatArray:
        """The true ``χu`` (simulation) at ``t`` (default: the estimator's time)."""
        time = self.time if t is None else t
        return np.concatenate([obj.true_values(time) for obj in self.objects])

    def apply(self) -> None:
        """Move the estimated poses (and the frames on them) to ``χ̂u``."""
        estimate = self.ekf.estimate
        for obj in self.objects:
            obj.apply_estimate(estimate[obj.columns])

    def step(self, t: float, dt: float, *, predict: bool = True) -> None:
        """One estimation step at time ``t`` (the frames of the sensors must be current)."""
        self.time = t
        if predict and t > 0.0:
            self.ekf.predict(dt)
        for obj in self.objects:
            obj.set_truth_time(t)
        self.apply()  # the prediction moved the estimate (constant velocity)
        corrected = False
        for sensor in self.sensors:
            stats = self.statistics[sensor.name]
            reading = sensor.read(t, self.geometry)
            status = reading.status
            if status == "idle":
                stats.last_status = "idle"
                continue
            stats.readings += 1
            if status == "dropout":
                stats.dropouts += 1
                stats.last_status = "dropout"
                continue
            if status == "miss":
                stats.misses += 1
                stats.last_status = "miss"
                continue
            stats.last_value = reading.value
            origin, direction = sensor.beam()
            prediction = self.model.predict(
                origin, direction, self._estimated_poses, hessian=self.second_order
            )
            if prediction is None:
                stats.unmatched += 1
                stats.last_status = "unmatched"
                continue
            stats.last_prediction = prediction.distance
            predicted = prediction.distance
            variance = max(sensor.sigma**2, 1e-12)
            if prediction.hessian_u is not None:
                # second-order filter: E[h] ≈ h(x̂) + ½ tr(∇²h P), and the curvature's
                # spread ½ tr(∇²h P ∇²h P) added to the measurement variance
                P = self.ekf.covariance()
                HP = prediction.hessian_u @ P
                predicted += 0.5 * float(np.trace(HP))
                variance += 0.5 * float(np.sum(HP * HP.T))
            innovation = reading.value - predicted
            stats.last_innovation = innovation
            S = self.ekf.innovation_variance(prediction.jacobian_u, variance)
            if not self.correcting:
                stats.last_status = "used"
                continue
            if innovation * innovation > self.gate_sigmas**2 * S:
                stats.rejected += 1
                stats.last_status = "rejected"
                continue
            self.ekf.correct(innovation, prediction.jacobian_u, variance)
            if self.batch_capable and self.relinearize_every:
                self._remember(prediction.body, origin, direction, reading.value,
                               max(sensor.sigma**2, 1e-12))
                self._used_since += 1
                if self._used_since >= self.relinearize_every:
                    self.relinearize()
            stats.used += 1
            stats.last_status = "used"
            corrected = True
        if corrected:
            self.apply()

    def _remember(
        self, body: str, origin: FloatArray, direction: FloatArray, z: float, variance: float
    ) -> None:
        buffers = self._history[body]
        count = self._history_count[body]
        if count == len(buffers[2]):
            buffers[:] = [np.concatenate([b, np.zeros_like(b)]) for b in buffers]
        buffers[0][count] = origin
        buffers[1][count] = direction
        buffers[2][count] = z
        buffers[3][count] = variance
        self._history_count[body] = count + 1

    def relinearize(self, iterations: int = 3) -> None:
        """Gauss–Newton on the prior and every stored beam (the MAP of constant coordinates):
        ``min (χ − χ0)ᵀ P0⁻¹ (χ − χ0) + Σ (z_i − h_i(χ))² / R_i``; then ``P`` = the inverse
        of the information at the solution. Beams that miss at an iterate drop out."""
        self._used_since = 0
        nu = self.n_uncertain
        chi = self.ekf.estimate.copy()
        information = self._prior_information
        for _ in range(iterations):
            information = self._prior_information.copy()
            gradient = self._prior_information @ (self._prior - chi)
            for obj in self.objects:
                count = self._history_count[obj.name]
                if not count:
                    continue
                buffers = self._history[obj.name]
                origins, directions = buffers[0][:count], buffers[1][:count]
                z, weights = buffers[2][:count], 1.0 / buffers[3][:count]
                T_base = obj.pose_at(chi[obj.columns])
                best_t = np.full(count, np.inf)
                best_grad = np.zeros((count, 3))
                for shape in obj.obj.shapes:
                    if shape.kind != "cylinder":
                        continue
                    t, grad, valid = ray_cylinder_batch(
                        origins, directions, T_base * shape.T_base_shape, shape.radius,
                        shape.length / 2.0,
                    )
                    closer = np.logical_and(valid, t < best_t)
                    best_t[closer] = t[closer]
                    best_grad[closer] = grad[closer]
                hit = np.isfinite(best_t)
                J = best_grad[hit] @ obj.directions  # N × k
                residual = z[hit] - best_t[hit]
                w = weights[hit]
                cols = obj.columns
                information[cols, cols] += J.T @ (J * w[:, None])
                gradient[cols] += J.T @ (residual * w)
            try:
                step = np.linalg.solve(information, gradient)
            except np.linalg.LinAlgError:
                return
            chi = chi + step
            if float(np.max(np.abs(step), initial=0.0)) < 1e-10:
                break
        if not np.all(np.isfinite(chi)):
            return
        try:
            covariance = np.linalg.inv(information)
        except np.linalg.LinAlgError:
            return
        ekf = self.ekf
        ekf.x[:nu] = chi  # constant coordinates: the state is χu itself
        ekf.P[:nu, :nu] = 0.5 * (covariance + covariance.T)
        ekf._refresh()
        self.relinearizations += 1

    # ---------------------------------------------------------------------------- report
    def report(self) -> dict[str, dict[str, float]]:
        """{coordinate: {final_estimate, truth, final_sigma, initial_estimate, initial_sigma}}."""
        sigma = self.ekf.sigma()
        truth = self.truth()
        coordinates = [c for obj in self.objects for c in obj.coordinates]
        return {
            name: {
                "final_estimate": float(self.ekf.estimate[i]),
                "truth": float(truth[i]),
                "final_sigma": float(sigma[i]),
                "final_error": float(self.ekf.estimate[i] - truth[i]),
                "initial_estimate": coordinates[i].initial,
                "initial_sigma": coordinates[i].sigma,
            }
            for i, name in enumerate(self.names)
        }

    def measurement_report(self) -> dict[str, dict[str, int]]:
        """Per sensor: readings, used, dropouts, misses, unmatched, rejected."""
        return {
            name: {
                "readings": s.readings,
                "used": s.used,
                "dropouts": s.dropouts,
                "misses": s.misses,
                "unmatched": s.unmatched,
                "rejected": s.rejected,
            }
            for name, s in self.statistics.items()
        }

    def series_header(self) -> list[str]:
        header: list[str] = []
        for name in self.names:
            header += [f"est:{name}", f"sigma:{name}", f"truth:{name}"]
        for sensor in self.sensors:
            header += [f"{sensor.name}:z", f"{sensor.name}:zhat", f"{sensor.name}:status"]
        return header

    def series_row(self) -> list[float]:
        sigma = self.ekf.sigma()
        truth = self.truth()
        row: list[float] = []
        for i in range(self.n_uncertain):
            row += [float(self.ekf.estimate[i]), float(sigma[i]), float(truth[i])]
        for sensor in self.sensors:
            s = self.statistics[sensor.name]
            code = STATUS_CODES.get(s.last_status, 0)
            row += [s.last_value, s.last_prediction, float(code)]
        return row
