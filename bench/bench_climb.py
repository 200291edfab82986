"""The S2.2 climb on the twin over many seeds: how many reach the start pose, and the peak kinetic energy.

Each seed moves the robot's placement behind the bump (sim.placement.jitter) and the seeded DDS hops,
so the climbs take different paths. Case i stands for ii, iii and v (the same terrain up to the start
pose; their conditions come after the climb), case iv climbs onto its plate. The figures: climbs that
stalled (goal 0) and the peak kinetic energy, median and maximum, next to what the servos can give
(docs/twin.md, "Step"). ``--timestep`` runs the same climbs at another physics step to compare.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main

from snake_bringup.inprocess import InProcessTrial, TrialSpec
from snake_core.config import SnakeConfig, load_config
from snake_hw.twin import energy_bound


def climb(config: SnakeConfig, case: str, seed: int, out: Path) -> tuple[str, float]:
    """One climb to the start pose: '' or the abort reason, and the peak kinetic energy (J, per 10 ms)."""
    trial = InProcessTrial(TrialSpec("P", case, seed, out, record=False, start="climb"), config)
    twin = trial.twin
    energies: list[float] = []
    trial.run_setup(lambda: energies.append(twin.kinetic_energy()))
    ending = trial.engine.ending
    return ("" if ending is None else ending.reason), max(energies)


def run(args: argparse.Namespace) -> Figures:
    overrides = {"sim.timestep": args.timestep} if args.timestep else None
    config = load_config(overrides=overrides)
    seeds = range(6 if args.quick else args.seeds)
    figures: Figures = {}
    bound = energy_bound(config)
    step = f"{config.sim.timestep * 1000:g} ms"
    for case in ("i", "iv"):
        start = time.monotonic()
        failed: list[str] = []
        peaks: list[float] = []
        with tempfile.TemporaryDirectory() as tmp:
            for seed in seeds:
                reason, peak = climb(config, case, seed, Path(tmp))
                peaks.append(peak)
                if reason:
                    failed.append(f"seed {seed}: {reason}")
                print(f"case {case} seed {seed}: {reason or 'start pose'}, peak {peak:.3f} J", flush=True)
        figures[f"climb.{case}.stalled"] = figure(len(failed), f"of {len(peaks)} climbs at {step}", "0")
        figures[f"climb.{case}.stalled"]["which"] = failed
        figures[f"climb.{case}.peak_energy_median"] = figure(statistics.median(peaks), "J")
        figures[f"climb.{case}.peak_energy_max"] = figure(max(peaks), "J", f"< {bound:.2f} (what the servos can give)")
        figures[f"climb.{case}.wall"] = figure(time.monotonic() - start, "s")
    return figures


def _extra(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=40, help="climbs per case (default 40)")
    parser.add_argument("--timestep", default="", help="physics step to use instead of sim.timestep, e.g. '5 ms'")


if __name__ == "__main__":
    main(run, __doc__.splitlines()[0], _extra)
