"""``snake demo``: one trial of P+HC on case i on the twin, with a summary and a side-view picture."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from snake_bringup.commands import trial
from snake_core.argtypes import name, out_dir
from snake_core.config import CASE_NAMES

HELP = "run the demo trial: P+HC on case i on the twin (what `make demo` runs)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=out_dir, default=Path("runs/demo"), help="folder for the trial (default: runs/demo)"
    )
    parser.add_argument("--controller", default="P+HC", type=name, help="controller (default: P+HC)")
    parser.add_argument("--case", default="i", choices=CASE_NAMES, help="case (default: i)")


def main(args: argparse.Namespace) -> int:
    # the demo folder holds the latest demo only; `snake trial` itself never overwrites a trial
    previous = args.out / f"{args.controller}_{args.case}_s0000"
    if previous.is_dir() and (previous / "result.json").is_file():
        shutil.rmtree(previous)
    parser = argparse.ArgumentParser()
    trial.add_arguments(parser)
    trial_args = parser.parse_args(
        ["--controller", args.controller, "--case", args.case, "--hardware", "sim", "--out", str(args.out)]
    )
    return trial.main(trial_args)
