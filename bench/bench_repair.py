"""Repair of damaged bags at scale: 200 randomly damaged copies each of a real trial bag, next to reading the whole bag.

The bag is a P+HC trial on case i recorded by the in-process runner, re-chunked into ~40 chunks (as
test/bringup/test_bag_repair.py does), plus a synthetic one. Each copy gets bit flips, zeroed blocks
and truncations; repair must keep every message of every chunk the damage did not touch. The floor is
the mcap library reading every message of the undamaged file; the ratio is repair's time per copy
(scan, validate, write the repaired file) over it.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test" / "bringup"))

import test_bag_repair as cases
from _common import Figures, figure, main

from snake_bringup.inprocess import TrialSpec, run_trial
from snake_bringup.recording.repair import RepairError, repair
from snake_core.config import load_config


def _bags(root: Path, duration: float) -> dict[str, Path]:
    spec = TrialSpec("P+HC", "i", 3, root, max_duration=duration)
    run_trial(spec, load_config())
    recorded = spec.trial_dir / "bag"
    size = next(recorded.glob("*.mcap")).stat().st_size
    trial = root / "trial"
    cases.rechunk(recorded, trial, chunk_size=max(4096, size // 40))
    return {"trial": trial, "synthetic": cases.synthetic_bag(root / "synthetic", "zstd", n=3000)}


def run(args: argparse.Namespace) -> Figures:
    copies = 40 if args.quick else args.copies
    figures: Figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for name, bag in _bags(root, 3.0 if args.quick else 20.0).items():
            mcap = next(bag.glob("*.mcap"))
            layout = cases.layout_of(mcap)
            start = time.perf_counter()
            cases.messages_of(mcap)
            floor = time.perf_counter() - start
            lost = invented = kept = total = 0
            spent = 0.0
            work = root / f"{name}_copies"
            work.mkdir()
            for copy, expected, _what in cases.damaged_copies(bag, work, copies, seed=1):
                start = time.perf_counter()
                try:
                    report = repair(copy)
                    out = report.output or next(copy.glob("*.mcap"))
                except RepairError:
                    out = None
                spent += time.perf_counter() - start
                got = cases.messages_of(out) if out is not None else cases.Counter()
                lost += sum((expected - got).values())
                invented += sum((got - layout.all_messages).values())
                kept += sum(got.values())
                total += sum(layout.all_messages.values())
                shutil.rmtree(copy)
            per_copy = spent / copies
            megabytes = len(layout.mcap) / 1e6
            figures[f"repair.{name}.copies"] = figure(copies, "copies", ">= 200")
            figures[f"repair.{name}.chunks"] = figure(len(layout.chunks), "chunks")
            figures[f"repair.{name}.lost_intact_messages"] = figure(lost, "messages", "0")
            figures[f"repair.{name}.invented_messages"] = figure(invented, "messages", "0")
            figures[f"repair.{name}.kept_fraction"] = figure(kept / total if total else 0.0, "")
            figures[f"repair.{name}.per_copy_s"] = figure(
                per_copy, "s", "", floor=floor, ratio=per_copy / floor if floor else None
            )
            figures[f"repair.{name}.mb_per_s"] = figure(megabytes / per_copy if per_copy else 0.0, "MB/s")
    return figures


def _extra(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--copies", type=int, default=200, help="damaged copies per bag (default 200)")


if __name__ == "__main__":
    main(run, __doc__ or "", _extra)
