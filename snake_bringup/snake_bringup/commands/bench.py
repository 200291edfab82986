"""``snake bench``: run the speed figures of bench/ and write bench/results.json."""

from __future__ import annotations

import argparse
import subprocess
import sys

from snake_core.config import config_dir

HELP = "run bench/ (all, or those whose names contain the given words) and write bench/results.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("only", nargs="*", help="run only benches whose file name contains one of these words")


def main(args: argparse.Namespace) -> int:
    runner = config_dir().parent / "bench" / "run_all.py"
    if not runner.is_file():
        print(f"snake bench: {runner} not found; the benches run from a source checkout", file=sys.stderr)
        return 2
    return subprocess.run([sys.executable, str(runner), *args.only], check=False).returncode
