"""Per-tick compute time of every registered controller on a climbing-like observation stream (goal: p99 <= 1 ms)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main

from snake_controllers import registry
from snake_controllers.base import build_controller
from snake_controllers.observation import ObservationBuilder
from snake_core.config import load_config
from snake_core.signals import MODE_POSITION, ContactReadings, ImuReading, MotorReadings


def run(args: argparse.Namespace) -> Figures:
    config = load_config()
    ticks = 2000 if args.quick else 6000  # 60 s of control at 100 Hz
    rng = np.random.default_rng(1)
    theta0 = np.radians([20.0, -35.0, 30.0, 10.0, -5.0, 0.0, 5.0, -10.0, 0.0, 75.0])
    figures: Figures = {}
    for name in registry.names():
        ctrl = build_controller(name, config)
        builder = ObservationBuilder(config.robot, config.motors)
        ctrl.reset(0.0, theta0)
        names = config.robot.pitch_names
        times = np.empty(ticks)
        theta = theta0.copy()
        for k in range(ticks):
            t = (k + 1) * 0.01
            # sensors at their own rates: motors 31 Hz, FSR and IMU 23 Hz (Section 2.1)
            if k % 3 == 0:
                r = MotorReadings.empty(names, tuple(range(10)), stamp=t)
                r.valid[:] = True
                r.position[:] = theta
                r.current[:] = rng.normal(0.0, 0.3, 10)
                builder.add_motors(r)
            if k % 4 == 0:
                f = rng.uniform(0.0, 3.0, 10) * (rng.random(10) > 0.3)
                builder.add_contact(ContactReadings(t, k, t, f, f / 2, f / 2, f, f, f > 0))
                builder.add_imu(ImuReading(t, (1.0, 0.0, 0.0, 0.0), math.pi - math.radians(90.0)))
            start = time.perf_counter()
            cmd = ctrl.update(t, builder.observation(t))
            times[k] = time.perf_counter() - start
            if cmd.mode[0] == MODE_POSITION:
                theta[:10] = cmd.goal[:10]
        figures[f"controllers.{name}.tick_median_ms"] = figure(float(np.median(times)) * 1e3, "ms")
        figures[f"controllers.{name}.tick_p99_ms"] = figure(float(np.percentile(times, 99)) * 1e3, "ms", "p99 <= 1 ms")
    return figures


if __name__ == "__main__":
    main(run, __doc__ or "")
