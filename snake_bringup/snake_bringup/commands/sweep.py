"""``snake sweep``: a grid or random sample over controller gains and twin ranges, trials x seeds each, then its analysis."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from snake_bringup.campaign import CampaignError, Progress, outcome_reasons
from snake_bringup.commands.campaign import add_run_arguments, add_selection_arguments, parse_varies, selection_problem
from snake_bringup.sweep import SweepError, manifest, plan_sweep, points, run_sweep, write_manifest
from snake_core.argtypes import duration, int_range, out_dir, positive_int, seed
from snake_core.config import load_config

HELP = "sweep config values (gains, twin ranges) over a grid or a random sample, locally or on Ray, then analyse"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_selection_arguments(parser, "controllers.default", ["i"])
    parser.add_argument(
        "--trials", type=positive_int, default=2, help="seeds per point, controller and case (default 2)"
    )
    parser.add_argument("--grid", type=int_range(0, 1000), default=0, help="N values per --vary key, every combination")
    parser.add_argument("--samples", type=int_range(0, 1_000_000), default=0, help="N random points in the ranges")
    parser.add_argument("--sample-seed", type=seed, default=0, help="seed of the random points (default 0)")
    parser.add_argument("--seed-base", type=seed, default=0, help="first trial seed of each point (default 0)")
    parser.add_argument("--max-duration", type=duration, default=0.0, help="end each trial after this many seconds")
    parser.add_argument(
        "--jobs",
        type=int_range(1, 1024),
        default=os.cpu_count() or 1,
        help="local trials in parallel (default: the cores)",
    )
    parser.add_argument("--out", type=out_dir, default=Path("runs/sweep"), help="sweep folder (default runs/sweep)")
    add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir)

    controllers = args.controllers or [config.controllers.default]
    problem = selection_problem(controllers, args.cases, args.ray_address)
    if problem:
        print(f"snake sweep: {problem}", file=sys.stderr)
        return 2
    varies = parse_varies(args.vary, config, args.config_dir, "sweep")
    if varies is None:
        return 2
    mode = {"grid": args.grid} if args.grid else {"samples": args.samples, "sample_seed": args.sample_seed}
    try:
        pts = points(varies, args.grid, args.samples, args.sample_seed)
        trials = plan_sweep(pts, controllers, args.cases, args.trials, args.out, args.seed_base, args.max_duration)
        write_manifest(
            args.out,
            manifest(varies, pts, controllers, args.cases, args.trials, args.seed_base, args.max_duration, mode),
        )
    except SweepError as exc:
        print(f"snake sweep: {exc}", file=sys.stderr)
        return 2
    where = f"Ray at {args.ray_address}" if args.ray_address else f"{args.jobs} local job(s)"
    print(
        f"snake sweep: {len(pts)} points x {len(controllers)} controllers x {len(args.cases)} cases x "
        f"{args.trials} seeds = {len(trials)} trials on {where} into {args.out}"
    )
    progress = Progress(len(trials))
    start = time.monotonic()
    try:
        results = run_sweep(
            trials, jobs=args.jobs, config_dir=args.config_dir, on_done=progress.update, ray_address=args.ray_address
        )
    except CampaignError as exc:
        print(f"\nsnake sweep: {exc}", file=sys.stderr)
        return 1
    wall = time.monotonic() - start
    wins = sum(r.outcome == "success" for r in results)
    print(f"\n{wins}/{len(results)} trials succeeded ({wall:.0f} s wall)")
    for reason, count in outcome_reasons(results).items():
        print(f"  {count:4d}  {reason}")
    if args.no_analysis:
        return 0
    from snake_analysis.sweep import SweepAnalysisError, analyze_sweep

    try:
        report = analyze_sweep(args.out, args.out / "analysis")
    except SweepAnalysisError as exc:
        print(f"snake sweep: analysis failed: {exc}", file=sys.stderr)
        return 1
    print(f"\nsweep report: {report.markdown}  ({len(report.figures)} figures, {report.trials} trials)")
    return 0
