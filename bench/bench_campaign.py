"""The paper's study on the twin (8 controllers x 5 cases x 5 trials, 2 jobs) next to 2 x its physics floor, and its success table.

The floor: each controller's trial on case i (seed 0) captured and its mj_step calls replayed alone
(bench/_floor.py) gives that controller's physics cost per simulated second; the campaign's floor is
its simulated seconds at those costs, on two cores at once.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main
from _floor import capture, replay

from snake_bringup.campaign import default_controllers, plan, run_campaign, success_table
from snake_bringup.inprocess import TrialSpec, run_trial
from snake_core.config import CASE_NAMES, load_config


def run(args: argparse.Namespace) -> Figures:
    config = load_config()
    controllers = args.controllers.split(",") if args.controllers else default_controllers(config)
    trials = 1 if args.quick else args.trials
    with tempfile.TemporaryDirectory(prefix="snake_campaign_") as tmp:
        out = Path(tmp)
        specs = plan(controllers, CASE_NAMES, trials, out)
        start, cpu0 = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN)
        results = run_campaign(specs, jobs=2)
        wall = time.monotonic() - start
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the two workers, reaped when the pool closed
        cpu = (cpu1.ru_utime + cpu1.ru_stime) - (cpu0.ru_utime + cpu0.ru_stime)
        from snake_analysis.report import analyze_folder

        a_start = time.monotonic()
        report = analyze_folder(out, out / "analysis")
        analysis = time.monotonic() - a_start
        print(success_table(results, controllers, list(CASE_NAMES)))
        print(f"  ({len(report.figures)} figures in the report)")
    settle = config.trial.settle_time
    sim_time = sum(settle + r.duration for r in results)  # the settling is simulated too, floor and trial alike
    cost: dict[str, float] = {}  # wall s of physics per simulated s, per controller
    cost_cpu: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="snake_floor_") as tmp:
        for name in controllers:
            cap = capture(lambda name=name: run_trial(TrialSpec(name, "i", 0, Path(tmp) / name), config))  # type: ignore[misc]
            cost[name] = min(replay(cap)[0] for _ in range(2)) / cap.sim_seconds
            cost_cpu[name] = min(replay(cap, time.process_time)[0] for _ in range(2)) / cap.sim_seconds
    floor_wall = sum((settle + r.duration) * cost[r.controller] for r in results) / 2.0  # two cores
    value, floor = sim_time / wall, sim_time / floor_wall
    floor_cpu = sum((settle + r.duration) * cost_cpu[r.controller] for r in results)
    figures: Figures = {
        f"campaign.{len(controllers)}x5x{trials}.jobs2.wall_s": figure(
            wall, "s", "<= 600 s for 8x5x5" if trials == 5 else ""
        ),
        f"campaign.{len(controllers)}x5x{trials}.analysis_s": figure(analysis, "s"),
        f"campaign.{len(controllers)}x5x{trials}.jobs2.sim_seconds_per_wall_second": figure(
            value, "x", "ratio >= 0.5 of 2 x floor", floor=floor, ratio=value / floor
        ),
        # CPU seconds of the workers against the floor's: the same ratio with the machine's other load taken out
        f"campaign.{len(controllers)}x5x{trials}.jobs2.sim_seconds_per_cpu_second": figure(
            sim_time / cpu, "x", "", floor=sim_time / floor_cpu, ratio=floor_cpu / cpu
        ),
        f"campaign.{len(controllers)}x5x{trials}.successes": figure(
            sum(r.outcome == "success" for r in results), "trials"
        ),
    }
    return figures


def extra(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=5, help="trials per controller and case (default 5)")
    parser.add_argument("--controllers", default="", help="comma-separated (default: the paper's eight)")


if __name__ == "__main__":
    main(run, (__doc__ or "").splitlines()[0], extra)
