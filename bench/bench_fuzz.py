"""Config and CLI fuzzing at scale: 100,000+ generated configs and argument lists (the cases of test/fuzzcases.py).

The figures: how many cases ran and failed (a traceback, a run past 2 s, a message over 2 kB), the
slowest case next to its floor (validating the untouched shipped section, the same path without the
hostile value), and the longest message.
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

import fuzzcases
from _common import Figures, figure, main
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from snake_core.config import check_file, config_dir

BATCH = 5000  # hypothesis keeps a tree of what it tried: fresh runs of this size keep memory flat


def _run(kind: str, count: int, body: object) -> str:
    """Run `count` cases of one kind, in batches of fresh seeds; '' or the first failure, in one line."""
    assert callable(body)
    done = 0
    while done < count:
        size = min(BATCH, count - done)

        @seed(random.getrandbits(64))
        @settings(max_examples=size, database=None, deadline=None, suppress_health_check=list(HealthCheck))
        @given(st.data())
        def cases(data: st.DataObject) -> None:
            body(data.draw)

        try:
            cases()
        except Exception as exc:  # a failing case: the figure says so, the other kinds still run
            return f"{kind}: {type(exc).__name__}: {str(exc)[:300]}"
        done += size
    return ""


def _floor() -> float:
    """Seconds to check one untouched shipped file: what each case costs without the hostile part."""
    files = sorted(config_dir().glob("*.yaml"))
    start = time.process_time()
    for path in files:
        check_file(path)
    return (time.process_time() - start) / len(files)


def run(args: argparse.Namespace) -> Figures:
    total = 3000 if args.quick else args.cases
    shares = {"value": total // 2, "yaml": total // 4, "argv": total - total // 2 - total // 4}
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        where = fuzzcases.places(scratch)
        start = time.perf_counter()
        failures.append(_run("value", shares["value"], fuzzcases.check_value))
        failures.append(_run("yaml", shares["yaml"], lambda draw: fuzzcases.check_yaml(draw, scratch)))
        failures.append(_run("argv", shares["argv"], lambda draw: fuzzcases.check_argv(draw, where)))
        wall = time.perf_counter() - start
    failures = [f for f in failures if f]
    for failure in failures:
        print(f"  FAILED {failure}", file=sys.stderr)
    stats = fuzzcases.STATS
    floor = _floor()
    ran = sum(stats.cases.values())
    print(f"  slowest case: {stats.worst}")
    figures: Figures = {
        "fuzz.cases": figure(ran, "cases", ">= 100000"),
        "fuzz.refused": figure(stats.refused, "cases"),
        "fuzz.failures": figure(len(failures), "failures", "0"),
        "fuzz.max_case_s": figure(
            stats.max_seconds, "s CPU", "< 2 s", floor=floor, ratio=stats.max_seconds / floor if floor else None
        ),
        "fuzz.max_case_wall_s": figure(stats.max_wall, "s", "< 20 s (a blocked case)"),
        "fuzz.max_message_bytes": figure(stats.max_message, "bytes", "<= 2048"),
        "fuzz.wall_s": figure(wall, "s"),
    }
    for kind, n in stats.cases.items():
        figures[f"fuzz.cases.{kind}"] = figure(n, "cases")
    return figures


def _extra(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cases", type=int, default=100_000, help="cases in all (default 100000)")


if __name__ == "__main__":
    main(run, __doc__ or "", _extra)
