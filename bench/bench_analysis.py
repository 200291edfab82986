"""Analysis time of one 100 s synthetic trial recorded at the trial graph's full rates (docs/interfaces.md)."""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main

from snake_analysis.report import analyze_folder
from snake_analysis.synth import demo_trial, write_trial
from snake_analysis.trial import default_constants, load_trial


def run(args: argparse.Namespace) -> Figures:
    duration = 20.0 if args.quick else 100.0
    repeats = 1 if args.quick else 3
    constants = default_constants()  # config loading is a once-per-process cost, not the trial's
    with tempfile.TemporaryDirectory() as tmp:
        trial = write_trial(Path(tmp), demo_trial("P+HC", "i", 0, duration=duration))
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            load_trial(trial, constants)
            times.append(time.perf_counter() - start)
        start = time.perf_counter()
        analyze_folder(trial, Path(tmp) / "out", constants)
        report = time.perf_counter() - start
    key = "analysis.trial_100s" if not args.quick else "analysis.trial_20s_quick"
    return {
        f"{key}.seconds": figure(statistics.median(times), "s", "<= 2 s" if not args.quick else ""),
        f"{key}.report_seconds": figure(report, "s", ""),
    }


if __name__ == "__main__":
    main(run, __doc__ or "")
