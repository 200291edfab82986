"""The FSR measurement circuit and calibration of S1.4-S1.5, forwards (bridge) and inverse (twin)."""

from __future__ import annotations

import math
from collections.abc import Sequence

G = 9.81  # m/s^2, the g of the S1.4 fit


def resistance_from_voltage(voltage: float, v_ref: float, r_m: float) -> float:
    """R = (V_ref / V - 1) * R_M; infinite for V <= 0 (no current through the FSR)."""
    if not math.isfinite(voltage):
        raise ValueError(f"FSR voltage is not a number: {voltage!r}")
    if voltage <= 0.0:
        return math.inf
    return (v_ref / voltage - 1.0) * r_m


def force_from_resistance(resistance: float, k: float, b: float, max_force: float) -> float:
    """ln F = k ln R + ln g + b, then negative -> 0 and above max_force -> max_force."""
    if resistance == math.inf:
        return 0.0
    if resistance <= 0.0:
        return max_force
    force = math.exp(k * math.log(resistance) + math.log(G) + b)
    return min(max(force, 0.0), max_force)


def force_from_voltage(voltage: float, k: float, b: float, v_ref: float, r_m: float, max_force: float) -> float:
    """The force in N that one FSR's divider voltage stands for."""
    return force_from_resistance(resistance_from_voltage(voltage, v_ref, r_m), k, b, max_force)


def voltage_from_force(force: float, k: float, b: float, v_ref: float, r_m: float) -> float:
    """The divider voltage an ideal calibrated FSR gives under ``force`` N (0 V when unloaded)."""
    if not math.isfinite(force):
        raise ValueError(f"force is not a number: {force!r}")
    if force <= 0.0:
        return 0.0
    resistance = math.exp((math.log(force) - math.log(G) - b) / k)
    return v_ref * r_m / (resistance + r_m)


def wheel_forces_from_voltages(
    voltages: Sequence[float],
    fits: Sequence[tuple[float, float]],
    v_ref: float,
    r_m: float,
    max_force: float,
) -> tuple[list[float], list[float]]:
    """Left and right forces per wheel from the 20 divider voltages (FSR 2k-1 left, 2k right of wheel k)."""
    if len(voltages) != len(fits) or len(voltages) % 2:
        raise ValueError(f"{len(voltages)} voltages for {len(fits)} calibrated sensors")
    forces = [force_from_voltage(v, k, b, v_ref, r_m, max_force) for v, (k, b) in zip(voltages, fits, strict=True)]
    return forces[0::2], forces[1::2]
