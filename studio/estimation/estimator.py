"""The estimation step of the tick: process model, simulated readings, EKF corrections.

Each tick, after the robots' forward kinematics (so that the sensors' frames are at the
tick's ``q``) and before the VKCs:

1. prediction: the EKF's process model over ``dt``; the true poses move (simulation);
2. measurement: every sensor due casts its beam against the true geometry (a sensor on a
   robot whose base is uncertain from where the robot truly is);
3. correction: the model ``h`` predicts the beam length from the estimated poses; if the
   prediction is informative (it hits an uncertain object, or the laser's robot base is
   uncertain), and the innovation passes the gate ``ν² ≤ gate² S``, the EKF corrects
   ``χ̂u``;
4. the object frames on the uncertain bodies (objects, robots) move to the estimate.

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
hit nothing), ``unmatched`` (it hit, but the model predicts no informative hit, e.g. a
beam on the table), ``rejected`` (the gate).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from studio.estimation.ekf import ExtendedKalmanFilter
from studio.estimation.measurements import LaserDistanceModel, ray_cylinder_batch
from studio.estimation.robot_base import UncertainRobot
from studio.estimation.uncertainty import UncertainBody, UncertainObject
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


class _BeamHistory:
    """The used beams, for re-linearisation: origin and direction (N × 3) in the frame of
    the laser's carrier base (the world when the carrier is certain), the carrier's index
    (−1: none), the reading ``z`` and its variance ``R``; buffers double when full."""

    def __init__(self, capacity: int = 256) -> None:
        self.origins = np.zeros((capacity, 3))
        self.directions = np.zeros((capacity, 3))
        self.carriers = np.full(capacity, -1, dtype=int)
        self.z = np.zeros(capacity)
        self.variance = np.zeros(capacity)
        self.count = 0

    def add(self, origin: FloatArray, direction: FloatArray, carrier: int, z: float,
            variance: float) -> None:
        if self.count == len(self.z):
            for name in ("origins", "directions", "carriers", "z", "variance"):
                buffer = getattr(self, name)
                setattr(self, name, np.concatenate([buffer, np.zeros_like(buffer)]))
        i = self.count
        self.origins[i] = origin
        self.directions[i] = direction
        self.carriers[i] = carrier
        self.z[i] = z
        self.variance[i] = variance
        self.count = i + 1


class Estimator:
    """Uncertain bodies, their EKF and the simulated sensors (see the module docstring).

    Args:
        bodies: the uncertain objects and robots, in the order of their ``χu`` columns.
        sensors: the simulated laser distance sensors.
        scene_objects: every object of the scene (the true geometry; the certain ones are
            modelled at their nominal poses).
        gate_sigmas: the innovation gate [σ of S].
    """

    def __init__(
        self,
        bodies: Sequence[UncertainBody],
        sensors: Sequence[LaserDistanceSensor],
        scene_objects: dict[str, SceneObject],
        *,
        gate_sigmas: float = GATE_SIGMAS,
    ) -> None:
        self.bodies = list(bodies)
        self.objects = [b for b in self.bodies if isinstance(b, UncertainObject)]
        self.robots = [b for b in self.bodies if isinstance(b, UncertainRobot)]
        self.sensors = list(sensors)
        coordinates = [c for body in self.bodies for c in body.coordinates]
        self.coordinates = coordinates
        self.names = [name for body in self.bodies for name in body.qualified_names]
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
            c.process == "constant" and c.process_noise == 0.0 for c in coordinates
        )
        self._prior = self.ekf.estimate.copy()
        P0 = self.ekf.covariance()
        self._prior_information = np.linalg.pinv(P0) if P0.size else P0
        self._history = _BeamHistory()
        self._used_since = 0
        self.relinearizations = 0
        by_name = {obj.name: obj for obj in self.objects}
        self.geometry = TrueGeometry(
            scene_objects, lambda name: by_name[name].T_world_true if name in by_name else None
        )
        self.model = LaserDistanceModel(
            self.bodies, self.n_uncertain, certain_objects=list(scene_objects.values())
        )
        #: per sensor: the uncertain body carrying it (a robot, or an object; None: the
        #: frame is on a certain body)
        bodies_by_name = {body.name: body for body in self.bodies}
        self.carriers: list[UncertainBody | None] = [
            bodies_by_name.get(sensor.frame.body) for sensor in self.sensors
        ]
        for sensor, carrier in zip(self.sensors, self.carriers, strict=True):
            if carrier is not None:
                # the simulated sensor sees where its carrier truly is
                sensor.true_correction = carrier.true_from_estimate
        self.statistics = {sensor.name: SensorStatistics() for sensor in self.sensors}
        self._estimated_poses: dict[str, pin.SE3] = {
            body.name: body.T_world_estimate for body in self.bodies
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
        return np.concatenate([body.true_values(time) for body in self.bodies])

    def apply(self) -> None:
        """Move the estimated poses (and the frames on them) to ``χ̂u``."""
        estimate = self.ekf.estimate
        for body in self.bodies:
            body.apply_estimate(estimate[body.columns])

    def step(self, t: float, dt: float, *, predict: bool = True) -> None:
        """One estimation step at time ``t`` (the frames of the sensors must be current)."""
        self.time = t
        if predict and t > 0.0:
            self.ekf.predict(dt)
        for body in self.bodies:
            body.set_truth_time(t)
        self.apply()  # the prediction moved the estimate (constant velocity)
        corrected = False
        for sensor, carrier in zip(self.sensors, self.carriers, strict=True):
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
                origin, direction, self._estimated_poses, carrier=carrier,
                hessian=self.second_order,
            )
            if prediction is None or not prediction.informative:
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
                self._remember(carrier, origin, direction, reading.value,
                               max(sensor.sigma**2, 1e-12))
                self._used_since += 1
                if self._used_since >= self.relinearize_every:
                    self.relinearize()
            stats.used += 1
            stats.last_status = "used"
            corrected = True
            if carrier is not None:
                self.apply()  # the next sensor on that body sees the corrected base
        if corrected:
            self.apply()

    def _remember(
        self, carrier: UncertainBody | None, origin: FloatArray, direction: FloatArray,
        z: float, variance: float,
    ) -> None:
        if carrier is None:
            self._history.add(origin, direction, -1, z, variance)
            return
        T = carrier.T_world_estimate  # the beam in the carrier's base frame
        self._history.add(T.actInv(origin), T.rotation.T @ direction,
                          self.bodies.index(carrier), z, variance)

    def relinearize(self, iterations: int = 3) -> None:
        """Gauss–Newton on the prior and every stored beam (the MAP of constant coordinates):
        ``min (χ − χ0)ᵀ P0⁻¹ (χ − χ0) + Σ (z_i − h_i(χ))² / R_i``; then ``P`` = the inverse
        of the information at the solution. Each beam is placed with its carrier's base at
        ``χ`` and hits the nearest cylinder at ``χ`` (the Jacobian rows of
        :class:`~studio.estimation.measurements.LaserDistanceModel`, vectorised); beams that
        miss at an iterate drop out."""
        self._used_since = 0
        nu = self.n_uncertain
        chi = self.ekf.estimate.copy()
        information = self._prior_information
        history = self._history
        count = history.count
        for _ in range(iterations):
            information = self._prior_information.copy()
            gradient = self._prior_information @ (self._prior - chi)
            if count:
                J, residual, weights = self._batch_rows(chi, count)
                information += J.T @ (J * weights[:, None])
                gradient += J.T @ (residual * weights)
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
        ekf.refresh()
        self.relinearizations += 1

    def _batch_rows(self, chi: FloatArray, count: int
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Jacobian rows (N' × nu), residuals ``z − h(χ)`` and weights ``1/R`` of the
        stored beams that hit a cylinder at ``χ``."""
        history = self._history
        poses = {body.name: body.pose_at(chi[body.columns]) for body in self.bodies}
        origins = history.origins[:count].copy()
        directions = history.directions[:count].copy()
        carriers = history.carriers[:count]
        carrier_rows = np.zeros((count, 6, self.n_uncertain))
        for index in np.unique(carriers):
            if index < 0:
                continue
            carrier = self.bodies[int(index)]
            mine = carriers == index
            T = poses[carrier.name]
            origins[mine] = origins[mine] @ T.rotation.T + T.translation
            directions[mine] = directions[mine] @ T.rotation.T
            carrier_rows[mine] = carrier.jacobian_at(T)
        best_t = np.full(count, np.inf)
        rows = np.zeros((count, self.n_uncertain))
        for cylinder in self.model.cylinders():
            name, uncertain, scene_object, T_base_shape, radius, half_length = cylinder
            T_base = poses[name] if uncertain is not None else scene_object.T_world_base
            t, g, valid = ray_cylinder_batch(origins, directions, T_base * T_base_shape,
                                             radius, half_length)
            closer = valid & (t < best_t)
            if not closer.any():
                continue
            best_t[closer] = t[closer]
            points = origins[closer] + t[closer, None] * directions[closer]
            g_c = g[closer]
            lever = np.cross(points, g_c)
            r = np.zeros((int(closer.sum()), self.n_uncertain))
            if uncertain is not None:
                Ju = uncertain.jacobian_at(T_base)
                r += g_c @ Ju[:3] + lever @ Ju[3:]
            Jc = carrier_rows[closer]
            r -= np.einsum("ni,nik->nk", g_c, Jc[:, :3]) + np.einsum(
                "ni,nik->nk", lever, Jc[:, 3:]
            )
            rows[closer] = r
        hit = np.isfinite(best_t)
        residual = history.z[:count][hit] - best_t[hit]
        return rows[hit], residual, 1.0 / history.variance[:count][hit]

    # ---------------------------------------------------------------------------- report
    def report(self) -> dict[str, dict[str, float | str]]:
        """{coordinate: {final_estimate, truth, final_sigma, final_error, initial_estimate,
        initial_sigma, unit}}, objects' and robot bases' coordinates alike; ``unit`` is "m"
        for a translation and "rad" for a yaw."""
        sigma = self.ekf.sigma()
        truth = self.truth()
        return {
            name: {
                "final_estimate": float(self.ekf.estimate[i]),
                "truth": float(truth[i]),
                "final_sigma": float(sigma[i]),
                "final_error": float(self.ekf.estimate[i] - truth[i]),
                "initial_estimate": self.coordinates[i].initial,
                "initial_sigma": self.coordinates[i].sigma,
                "unit": "rad" if self.coordinates[i].is_rotation else "m",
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
