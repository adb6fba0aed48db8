"""A driver plug-in as a lab would ship it: a distribution with an ``itasc_studio.drivers``
entry point, installed into a temporary folder on ``sys.path`` (found by
``importlib.metadata`` like any installed package)."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

#: the plug-in's module: a "hardware" arm whose servo runs on its own wall clock
FAKE_ARM = textwrap.dedent('''
    """A fake hardware arm: a servo thread integrates the last velocity command."""

    import threading

    import numpy as np

    from studio.drivers import DriverOptions, DriverStatus, JointReading, RobotDriver
    from studio.drivers import ServoThread


    class FakeArmOptions(DriverOptions):
        servo_period: float = 0.005


    class FakeArmDriver(RobotDriver):
        type_name = "fake_arm"
        Options = FakeArmOptions
        lockstep = False  # the arm moves on its own clock

        def _configure(self, setup):
            self._lock = threading.RLock()  # fault() holds the robot from the servo thread
            self.q = np.array(setup.q0, dtype=float)
            self.qdot = np.zeros_like(self.q)
            self.command = np.zeros_like(self.q)
            self.time = 0.0
            #: per servo tick: (time, moved, status, missed ticks) - what the arm did
            self.log = []
            self.servo = ServoThread(self._servo, self.options.servo_period)

        def start(self):
            super().start()
            self.servo.start()

        def stop(self):
            super().stop()
            self.servo.stop()

        def _command(self, qdot_desired):
            with self._lock:
                self.command = np.array(qdot_desired, dtype=float)

        def _hold(self):
            with self._lock:
                self.command = np.zeros_like(self.command)
                self.qdot = np.zeros_like(self.qdot)

        def _servo(self, t):
            with self._lock:
                self.servo_tick(t)
                period = self.options.servo_period
                moving = self.status is DriverStatus.RUNNING and bool(np.any(self.command))
                if moving:
                    self.qdot = self.command.copy()
                    self.q = self.q + period * self.qdot
                self.time = t
                self.log.append((t, moving, self.status, self.watchdog.missed))

        def read(self):
            with self._lock:
                return JointReading(self.q.copy(), self.qdot.copy(), self.time, self.status)
''')

ENTRY_POINTS = "[itasc_studio.drivers]\nfake_arm = fake_lab_arm:FakeArmDriver\n"
METADATA = "Metadata-Version: 2.1\nName: fake-lab-arm\nVersion: 0.1\n"


@pytest.fixture
def fake_arm_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """Install the fake arm plug-in (a real distribution on sys.path); yields its name."""
    site = tmp_path / "site"
    info = site / "fake_lab_arm-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(METADATA, encoding="utf-8")
    (info / "entry_points.txt").write_text(ENTRY_POINTS, encoding="utf-8")
    (site / "fake_lab_arm.py").write_text(FAKE_ARM, encoding="utf-8")
    monkeypatch.syspath_prepend(str(site))
    yield "fake_arm"
