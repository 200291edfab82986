"""``snake trial``: one trial of a controller on a case, on the twin or the robot, recorded as a bag."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snake_bringup.engine import ResultError
from snake_bringup.launcher import TrialLauncher, TrialPlan
from snake_bringup.monitor import Console
from snake_bringup.preflight import check_robot_ports
from snake_bringup.summary import print_summary, write_pictures
from snake_core.argtypes import duration, existing_dir, name, out_dir, seed
from snake_core.config import CASE_NAMES, load_config

HELP = "run one trial (twin or robot) through the ROS graph, record it, and summarise it"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controller", required=True, type=name, help="registered controller name (see `snake controllers`)"
    )
    parser.add_argument("--case", required=True, choices=CASE_NAMES, help="terrain case of Section 2.3")
    parser.add_argument(
        "--hardware", choices=("sim", "real"), default="sim", help="the MuJoCo twin (default) or the robot"
    )
    parser.add_argument("--out", type=out_dir, default=Path("runs"), help="folder for the trial folder (default: runs)")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the twin (default 0)")
    parser.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    parser.add_argument(
        "--start",
        choices=("settle", "climb", "none"),
        default="",
        help="how the trial starts: twin placement (settle, twin default) or the S2.2 climb (robot default)",
    )
    parser.add_argument(
        "--real-time", action="store_true", help="run the twin against the wall clock instead of as fast as possible"
    )
    parser.add_argument(
        "--max-duration",
        type=duration,
        default=0.0,
        help="end the trial after this many seconds (default: trial.max_duration)",
    )
    parser.add_argument("--no-picture", action="store_true", help="skip the side-view picture")


def main(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir)
    from snake_controllers.registry import names

    if args.controller not in names():
        print(f"snake trial: no controller {args.controller!r}; registered: {', '.join(names())}", file=sys.stderr)
        return 2
    if args.hardware == "real":
        # before any node starts: a robot that is not there is one clear line and exit 1, not a 10 s wait
        problems = check_robot_ports(config)
        if problems:
            also = "".join(f"; also the {p.what} port {p.port}: {p.problem}" for p in problems[1:])
            print(f"snake trial: {problems[0].message()}{also}", file=sys.stderr)
            return 1
    plan = TrialPlan(
        controller=args.controller,
        case=args.case,
        hardware=args.hardware,
        seed=args.seed,
        out=args.out,
        config_dir=args.config_dir,
        start=args.start,
        real_time=args.real_time,
        max_duration=args.max_duration,
    )
    plan.claim_folder()
    print(
        f"snake trial: {plan.trial_id} on the {'twin' if args.hardware == 'sim' else 'robot'}, writing {plan.trial_dir}"
    )
    try:
        result = TrialLauncher(plan, config, console=Console(sys.stdout, args.hardware)).run()
    except ResultError as exc:
        print(f"snake trial: the trial ran but its result was not saved: {exc}", file=sys.stderr)
        return 1
    pictures = [] if args.no_picture else write_pictures(plan.trial_dir, config)
    print_summary(plan.trial_dir, result, pictures)
    return 0 if result.outcome != "aborted" else 1
