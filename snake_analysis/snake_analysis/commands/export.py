"""``snake bag export``: a trial's time series on the 60 Hz tracking timeline as CSV or Parquet."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "write a bag's time series, aligned on the 60 Hz tracking timeline, as CSV or Parquet"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from snake_analysis.export import EXPORTABLE, FORMATS

    parser.add_argument(
        "bag", type=Path, metavar="BAG", help="a trial directory (result.json + bag/) or a bag directory"
    )
    parser.add_argument(
        "--topics",
        nargs="+",
        default=None,
        metavar="TOPIC",
        help="topics to export, space- or comma-separated (default: all of " + ", ".join(EXPORTABLE) + ")",
    )
    parser.add_argument("--format", choices=FORMATS, default="csv", help="output format (default: csv)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output file (default: BAG/export.csv or BAG/export.parquet)"
    )


def main(args: argparse.Namespace) -> int:
    from snake_analysis.export import ExportError, load, parse_topics, write

    try:
        topics = parse_topics(args.topics)
        tab = load(args.bag, topics)
        out = args.out or Path(args.bag) / f"export.{args.format}"
        write(tab, out, args.format)
    except ExportError as exc:
        print(f"snake bag export: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out}: {tab.rows} frames at 60 Hz x {len(tab.names)} columns ({', '.join(topics)})")
    print(f"  time columns: stamp_s ({tab.meta['clock']}); trial_time_s (s since the first frame)")
    if tab.meta["absent_topics"]:
        print(f"  not in the bag (columns empty): {tab.meta['absent_topics']}")
    return 0
