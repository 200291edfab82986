"""``snake bag repair``: keep every intact chunk of a killed or damaged bag, in a new file beside the original."""

from __future__ import annotations

import argparse
import sys

from snake_bringup.recording.repair import RepairError, repair
from snake_core.argtypes import existing_dir, out_dir

HELP = "write what reads back of a killed or damaged bag into a new MCAP beside it (the original is never changed)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=existing_dir, metavar="BAG", help="a bag directory (metadata.yaml and .mcap)")
    parser.add_argument(
        "--out",
        type=out_dir,
        default=None,
        help="write a new bag directory here instead (default: <name>.repaired.mcap in BAG, named by metadata.yaml)",
    )


def main(args: argparse.Namespace) -> int:
    try:
        report = repair(args.bag, args.out)
    except RepairError as exc:
        print(f"snake bag repair: {exc}", file=sys.stderr)
        return 1
    for line in report.lines():
        print(line)
    return 0
