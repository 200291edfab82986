"""Analysis of one recorded trial (load_trial) next to rosbags' reader deserialising the same topics of the same bag."""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main

from snake_analysis.bag import TOPICS, snake_typestore
from snake_analysis.report import analyze_folder
from snake_analysis.trial import default_constants, load_trial
from snake_bringup.inprocess import TrialSpec, run_trial
from snake_core.config import load_config


def rosbags_floor(bag: Path, store: object) -> float:
    """Seconds for rosbags' Reader to read and deserialise every message of the analysed topics."""
    from rosbags.rosbag2 import Reader

    start = time.perf_counter()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        deserialize = store.deserialize_cdr  # type: ignore[attr-defined]
        for conn, _ts, raw in reader.messages(connections=conns):
            deserialize(raw, conn.msgtype)
    return time.perf_counter() - start


def run(args: argparse.Namespace) -> Figures:
    repeats = 1 if args.quick else 5
    constants = default_constants()  # config loading is a once-per-process cost, not the trial's
    store = snake_typestore()  # the floor's type store is built once, outside its timing
    with tempfile.TemporaryDirectory() as tmp:
        spec = TrialSpec("P+HC", "i", 0, Path(tmp), max_duration=20.0 if args.quick else 100.0)
        result = run_trial(spec, load_config())
        trial = spec.trial_dir
        ours, floors = [], []
        for _ in range(repeats):  # interleaved: both see the same load
            start = time.perf_counter()
            load_trial(trial, constants)
            ours.append(time.perf_counter() - start)
            floors.append(rosbags_floor(trial / "bag", store))
        start = time.perf_counter()
        analyze_folder(trial, Path(tmp) / "out", constants)
        report = time.perf_counter() - start
    value, floor = statistics.median(ours), statistics.median(floors)
    return {
        "analysis.trial.load_seconds": figure(value, "s", "ratio <= 1.5", floor=floor, ratio=value / floor),
        "analysis.trial.sim_seconds": figure(result.duration, "s"),
        "analysis.trial.report_seconds": figure(report, "s"),
    }


if __name__ == "__main__":
    main(run, __doc__ or "")
