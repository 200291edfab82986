"""Wall time of the paper's study on the twin: 8 controllers x 5 cases x 5 trials with 2 jobs (goal <= 10 min), and its success table."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main

from snake_bringup.campaign import default_controllers, plan, run_campaign, success_table
from snake_core.config import CASE_NAMES, load_config


def run(args: argparse.Namespace) -> Figures:
    config = load_config()
    controllers = default_controllers(config)
    trials = 1 if args.quick else 5
    with tempfile.TemporaryDirectory(prefix="snake_campaign_") as tmp:
        out = Path(tmp)
        specs = plan(controllers, CASE_NAMES, trials, out)
        start = time.monotonic()
        results = run_campaign(specs, jobs=2)
        wall = time.monotonic() - start
        from snake_analysis.report import analyze_folder

        a_start = time.monotonic()
        report = analyze_folder(out, out / "analysis")
        analysis = time.monotonic() - a_start
        print(success_table(results, controllers, list(CASE_NAMES)))
        print(f"  ({len(report.figures)} figures in the report)")
    sim_time = sum(r.duration for r in results)
    figures: Figures = {
        f"campaign.{len(controllers)}x5x{trials}.jobs2.wall_s": figure(
            wall, "s", "<= 600 s for 8x5x5" if trials == 5 else ""
        ),
        f"campaign.{len(controllers)}x5x{trials}.analysis_s": figure(analysis, "s"),
        f"campaign.{len(controllers)}x5x{trials}.trial_seconds_per_wall_second": figure(sim_time / wall, "x"),
        f"campaign.{len(controllers)}x5x{trials}.successes": figure(
            sum(r.outcome == "success" for r in results), "trials"
        ),
    }
    return figures


if __name__ == "__main__":
    main(run, __doc__.splitlines()[0])
