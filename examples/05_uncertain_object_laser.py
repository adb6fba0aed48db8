"""05 — An uncertain object located by a laser: the estimate converges to the truth.

What it teaches
    iTaSC models what is not known exactly with *uncertainty coordinates* ``χu``: here the
    position ``x, y`` of a barrel's base, offset from its nominal (believed) pose. The
    object frames on the barrel follow the *estimate* ``χ̂u``, so every task on the barrel
    is done relative to where the barrel is believed to be. A sensor corrects the belief:
    a laser distance sensor on the robot's tool measures the beam length to the TRUE
    barrel, and an extended Kalman filter (EKF) moves ``χ̂u`` towards the truth.

    ``app.add_uncertainty(body, [UncertaintyCoordinate(...)])`` declares the coordinates
    (initial estimate, σ, and — in simulation — the truth); ``app.add_laser_sensor(...)``
    adds a simulated sensor on an object frame (beam along its +z); ``app.estimator``
    holds the estimate, its σ and the truth after ``configure()``.

The scene: a Panda with a laser pointer; a barrel (radius 0.15 m) whose true position is
(+1.0 cm, +2.8 cm) from the nominal one. The task (a ``laser_on_cylinder`` VKC from the
barrel's axis to the laser): the spot sweeps sideways on the barrel (``theta``, a sine),
at a fixed height ``h``, the beam perpendicular to the surface and 0.30 m long. A distance
along the beam sees only the barrel's position along the beam; the sweep turns the beam
and so makes the other direction observable as well.

It prints the estimate against the truth over time, and the beam length the sensor
really measures: far from 0.30 m while the belief is wrong, 0.30 m once it is right.

Run:  python examples/05_uncertain_object_laser.py [--duration 10]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from studio.application import Application
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Setpoint, Sine

TRUTH = {"x": 0.010, "y": 0.028}  # where the barrel really is, from its nominal pose [m]


def build() -> Application:
    app = Application(rate_hz=500)
    # the laser points at the barrel (theta = −0.267 rad, h = −0.04 m, beam 0.30 m)
    app.add_robot("Robot", "panda",
                  q=[-0.906974, -0.906941, 0.850297, -2.395425, -0.161525, 3.28422, 0.785])
    app.add_object("Barrel", "barrel", T_world_base=pose_from_xyz_rpy((0.95, 0.0, 0.0)),
                   parameters={"radius": 0.15, "height": 0.9})
    app.add_uncertainty("Barrel", [
        UncertaintyCoordinate(axis, axis, initial=0.0, sigma=0.05, truth=value)
        for axis, value in TRUTH.items()
    ])
    app.add_laser_sensor("laser_distance", "laser", sigma=0.001, rate_hz=100.0,
                         dropout=0.02, max_range=2.0, seed=7)
    app.add_object_frame("laser", "panda_hand_tcp", "Robot")  # the beam runs along z
    # on the barrel's axis, 0.7 m up, turned by π: theta = 0 faces the robot
    app.add_object_frame("barrel_axis", "base", "Barrel",
                         pose_from_xyz_rpy((0.0, 0.0, 0.7), (0.0, 0.0, math.pi)))
    app.add_virtual_kinematic_chain("VKC_Laser", "barrel_axis", "laser", "laser_on_cylinder",
                                    radius=0.15)
    sweep = Sine(offset=[-0.2667, -0.04], amplitude=[0.25, 0.0], frequency=0.2)
    app.add_constraint_controller("CC_Spot", "barrel_axis", "laser", "VKC_Laser", 1,
                                  outputs=["theta", "h"], kp=10.0, active=True,
                                  trajectory=sweep)
    app.add_constraint_controller("CC_Beam", "barrel_axis", "laser", "VKC_Laser", 1,
                                  outputs=["beam_rx", "beam_ry", "d"], kp=10.0, active=True,
                                  trajectory=Setpoint([0.0, 0.0, 0.30]))
    app.add_solver("Solver", "wdls")
    app.configure()
    return app


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    duration = parser.parse_args().duration
    app = build()
    estimator = app.estimator
    assert estimator is not None  # the barrel has uncertainty coordinates
    sensor = estimator.statistics["laser_distance"]
    truth = estimator.truth()
    steps = round(duration * app.rate_hz)
    report_at = {round(t * app.rate_hz) for t in (0.02, 0.1, 0.3, 1, 2, 5, 10, 20, 50)}
    print(f"truth: x {truth[0] * 1000:+.2f} mm, y {truth[1] * 1000:+.2f} mm")
    print(f"{'t [s]':>6} {'x est [mm]':>11} {'y est [mm]':>11} {'sigma x':>8} {'sigma y':>8}")
    readings: list[tuple[float, float]] = []  # (time, beam length measured on the true barrel)
    for step in range(1, steps + 1):
        app.tick()
        if sensor.readings > len(readings):
            readings.append((app.time, sensor.last_value))
        if step in report_at or step == steps:
            x, y = estimator.estimate * 1000
            sx, sy = estimator.ekf.sigma() * 1000
            print(f"{app.time:6.2f} {x:+11.3f} {y:+11.3f} {sx:8.3f} {sy:8.3f}")
    error = (estimator.estimate - truth) * 1000
    sigma = estimator.ekf.sigma() * 1000
    print(f"initial estimate error: {np.linalg.norm(truth) * 1000:.3f} mm")
    print(f"final estimate error x: {error[0]:+.3f} mm (sigma {sigma[0]:.3f} mm)")
    print(f"final estimate error y: {error[1]:+.3f} mm (sigma {sigma[1]:.3f} mm)")
    # the beam length asked for is 0.30 m to the BELIEVED barrel; the laser measures the true
    # one (1 mm noise at 100 Hz, so averaged over 10 or 50 readings)
    first = np.mean([z for t, z in readings if t <= 0.1 + 1e-9])
    last = np.mean([z for t, z in readings if t > app.time - 0.5])
    print(f"true beam length, first 0.1 s: {first:.4f} m (task: 0.3000 m to the estimate)")
    print(f"true beam length, last 0.5 s: {last:.4f} m")
    print(f"readings used: {sensor.used} of {sensor.readings} ({sensor.dropouts} dropouts)")

if __name__ == "__main__":
    main()
