"""The FSR board and IMU as the twin produces them: raw divider voltages through the inverse calibration (S1.4-S1.5)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from snake_core.config import SnakeConfig
from snake_core.fsr import G, force_from_voltage

FloatArray = NDArray[np.float64]


class FsrBoard:
    """Twenty FSR circuits: wheel forces in, voltages and the bridge's converted forces out."""

    def __init__(self, config: SnakeConfig, rng: np.random.Generator) -> None:
        circuit = config.sensors.fsr
        self.v_ref = circuit.v_ref
        self.r_m = circuit.r_m
        self.max_force = circuit.max_force
        self.fits = config.fsr_calibration.fits
        self.noise = config.sim.noise.fsr_voltage
        self.step = config.sim.noise.fsr_voltage_step
        self.threshold = config.sim.fsr.threshold
        self.rng = rng
        self._k = np.array([k for k, _ in self.fits])
        self._b = np.array([b for _, b in self.fits])
        # the voltages are quantised to the ADC step, so each sensor sees few distinct values: the
        # bridge's own scalar conversion is cached per (sensor, voltage), which gives identical forces
        self._cache: list[dict[float, float]] = [{} for _ in self.fits]

    def voltages(self, wheel_force: FloatArray) -> FloatArray:
        """Voltages of FSR 1..20 for each wheel's force normal to its link; each side carries half.

        Vectorised snake_core.fsr.voltage_from_force (test_twin_sensors checks they agree). Below its
        actuation force (sim.fsr.threshold, FSR 400 data sheet) an FSR stays an open circuit: 0 V.
        """
        halves = np.repeat(np.maximum(wheel_force, 0.0) / 2.0, 2)
        loaded = halves > self.threshold
        resistance = np.exp((np.log(np.where(loaded, halves, 1.0)) - math.log(G) - self._b) / self._k)
        volts = np.where(loaded, self.v_ref * self.r_m / (resistance + self.r_m), 0.0)
        if self.noise > 0.0:
            volts = volts + loaded * self.rng.normal(0.0, self.noise, volts.shape)
        if self.step > 0.0:
            volts = np.round(volts / self.step) * self.step
        # An unloaded FSR is an open circuit: exactly 0 V, whatever the noise (S1.4's arm stopper).
        out: FloatArray = np.where(loaded, np.clip(volts, 0.0, self.v_ref), 0.0)
        return out

    def convert(self, volts: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The bridge's conversion (snake_core.fsr.force_from_voltage, unchanged): left and right forces per wheel."""
        out = np.empty(len(self.fits))
        for i, (v, cache, (k, b)) in enumerate(zip(volts.tolist(), self._cache, self.fits, strict=True)):
            f = cache.get(v)
            if f is None:
                f = force_from_voltage(v, k, b, self.v_ref, self.r_m, self.max_force)
                if len(cache) < 65536:
                    cache[v] = f
            out[i] = f
        return out[0::2].copy(), out[1::2].copy()
