"""``snake analyze``: metrics, statistics, figures and a report from one trial or a folder of trials."""

from __future__ import annotations

import argparse
import sys

from snake_core.argtypes import existing_path, out_dir

HELP = "analyse trial bags: the paper's metrics (S3.1, S4), S3.3 statistics, CSV, figures and a report"


def figure_formats(text: str) -> tuple[str, ...]:
    """One --formats item: a comma-separated list of pdf, svg, png."""
    items = tuple(f for f in text.replace(",", " ").split() if f)
    bad = [f for f in items if f not in ("pdf", "svg", "png")]
    if bad or not items:
        raise argparse.ArgumentTypeError(f"{text!r}: choose from pdf, svg, png")
    return items


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "path",
        # checked here, before main imports the analysis stack (about 3 s of CPU): a mistyped path is
        # refused at once
        type=existing_path,
        metavar="BAG_OR_DIR",
        help="a trial directory (result.json + bag/), a bag directory (metadata.yaml), or a folder of trials",
    )
    parser.add_argument(
        "--out",
        type=out_dir,
        default=None,
        help="where to write CSV, PNG and report.md/report.html (default: BAG_OR_DIR/analysis)",
    )
    parser.add_argument("--quiet", action="store_true", help="print only problems")
    parser.add_argument(
        "--formats",
        nargs="+",
        type=figure_formats,
        default=[("pdf", "svg", "png")],
        metavar="FMT",
        help="figure files to write, space- or comma-separated, from pdf svg png (default: all; png always)",
    )
    parser.add_argument(
        "--no-pictures", action="store_true", help="skip the side views of the first trial of each controller"
    )


def main(args: argparse.Namespace) -> int:
    from snake_analysis.report import ReportError, analyze_folder

    def skip(path: str, why: str) -> None:
        print(f"snake analyze: skipped {path}: {why}", file=sys.stderr)

    try:
        formats = tuple(f for item in args.formats for f in item)
        report = analyze_folder(args.path, args.out, on_skip=skip, pictures=not args.no_pictures, formats=formats)
    except ReportError as exc:
        print(f"snake analyze: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"analysed {len(report.trials)} trial(s), skipped {len(report.skipped)}")
        for g in report.groups:
            rate = 100.0 * g.successes / g.trials
            print(f"  {g.controller:<12} case {g.case:<4} {g.trials} trial(s), success {rate:.0f}%")
        print(f"report: {report.html}")
        print(f"        {report.markdown}")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="snake analyze", description=HELP)
    add_arguments(parser)
    raise SystemExit(main(parser.parse_args()))
