"""``snake campaign``: the controllers x cases x trials study on the twin, in-process, then its analysis."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from snake_bringup.campaign import Progress, default_controllers, outcome_reasons, plan, run_campaign, success_table
from snake_core.argtypes import duration, existing_dir, int_range, out_dir, positive_int, seed
from snake_core.argtypes import names as name_list
from snake_core.config import CASE_NAMES, load_config

HELP = "run many twin trials in-process (resumable, parallel), then analyse them into a report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controllers",
        type=name_list,
        default=None,
        help="comma-separated controller names (default: the paper's eight)",
    )
    parser.add_argument(
        "--cases", type=name_list, default=list(CASE_NAMES), help="comma-separated cases (default: i,ii,iii,iv,v)"
    )
    parser.add_argument(
        "--trials", type=positive_int, default=5, help="trials per controller and case, one seed each (default 5)"
    )
    parser.add_argument("--jobs", type=int_range(1, 1024), default=1, help="trials run in parallel (default 1)")
    parser.add_argument(
        "--out", type=out_dir, default=Path("runs/campaign"), help="campaign folder (default runs/campaign)"
    )
    parser.add_argument(
        "--seed-base", type=seed, default=0, help="seed of each controller and case's first trial (default 0)"
    )
    parser.add_argument(
        "--max-duration",
        type=duration,
        default=0.0,
        help="end each trial after this many seconds (default: trial.max_duration)",
    )
    parser.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    parser.add_argument("--no-analysis", action="store_true", help="run the trials only")


def main(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir)
    from snake_controllers.registry import names

    controllers = args.controllers or default_controllers(config)
    unknown = [c for c in controllers if c not in names()]
    bad_cases = [c for c in args.cases if c not in CASE_NAMES]
    if unknown or bad_cases:
        what = (
            f"controllers {unknown} are not registered ({', '.join(names())})"
            if unknown
            else f"cases {bad_cases} are not among {', '.join(CASE_NAMES)}"
        )
        print(f"snake campaign: {what}", file=sys.stderr)
        return 2
    specs = plan(controllers, args.cases, args.trials, args.out, args.seed_base, args.max_duration)
    print(
        f"snake campaign: {len(specs)} trials ({len(controllers)} controllers x {len(args.cases)} cases x {args.trials}) with {args.jobs} job(s) into {args.out}"
    )
    progress = Progress(len(specs))
    start = time.monotonic()
    results = run_campaign(specs, jobs=args.jobs, config_dir=args.config_dir, on_done=progress.update)
    wall = time.monotonic() - start
    table = success_table(results, controllers, args.cases)
    (args.out / "success.md").write_text(f"# Success (trials succeeded / run)\n\n{table}\n")
    print(f"\nsuccess per controller and case ({wall:.0f} s wall):\n{table}\n")
    for reason, count in outcome_reasons(results).items():
        print(f"  {count:4d}  {reason}")
    if args.no_analysis:
        return 0
    from snake_analysis.report import ReportError, analyze_folder

    try:
        report = analyze_folder(
            args.out,
            args.out / "analysis",
            on_skip=lambda path, why: print(f"  skipped {path}: {why}", file=sys.stderr),
        )
    except ReportError as exc:
        print(f"snake campaign: analysis failed: {exc}", file=sys.stderr)
        return 1
    print(f"\nreport: {report.markdown}  ({len(report.figures)} figures, {len(report.trials)} trials analysed)")
    return 0
