"""A twin trial's FSR divider voltages and IMU quaternion as simboard events (firmware/harness/simboard.c).

    python firmware/tools/twin_events.py BAG_DIR > events.txt
    python firmware/tools/twin_events.py --controller P+HC --case i --duration 20 --out events.txt

The twin computes the voltages through the inverse S1.4 calibration (snake_hw.twin.sensors) and records
them in /contact_forces (voltage_left/right); /imu carries its quaternion. Each message becomes an event
at its stamp minus the first stamp plus ``--offset`` (default 1.2 s: past the firmware's 1 s IMU power-on
window), so `simboard --events events.txt` replays the trial on the real firmware for the real bridge.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import IO, Any


class EventsError(Exception):
    """The bag has no /contact_forces, or the trial could not run."""


def bag_events(bag: Path, offset: float, out: IO[str]) -> int:
    """Write the events of ``bag``; returns how many."""
    from rosbags.rosbag2 import Reader

    from snake_analysis.bag import snake_typestore

    rows: list[tuple[float, str, Any]] = []
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in ("/contact_forces", "/imu")]
        store = snake_typestore()
        for conn, _ts, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            rows.append((stamp, conn.topic, msg))
    if not any(topic == "/contact_forces" for _, topic, _ in rows):
        raise EventsError(f"{bag}: no /contact_forces messages")
    rows.sort(key=lambda r: r[0])
    t0 = rows[0][0]
    n = 0
    first = {"/contact_forces": True, "/imu": True}
    for stamp, topic, msg in rows:
        t = stamp - t0 + offset
        if topic == "/contact_forces":
            volts = [v for pair in zip(msg.voltage_left, msg.voltage_right, strict=True) for v in pair]
            text = "vall " + " ".join(f"{v:.6f}" for v in volts)
        else:
            q = msg.orientation
            text = f"q {q.w:.6f} {q.x:.6f} {q.y:.6f} {q.z:.6f}"
        if first[topic]:  # the board starts in the trial's first state
            out.write(f"0 {text}\n")
            first[topic] = False
        out.write(f"{t:.6f} {text}\n")
        n += 1
    return n


def run_trial(controller: str, case: str, duration: float, seed: int, where: Path) -> Path:
    """One in-process twin trial (the trial engine's runner); returns its bag directory."""
    from snake_bringup.inprocess import TrialSpec
    from snake_bringup.inprocess import run_trial as run
    from snake_core.config import load_config

    spec = TrialSpec(controller=controller, case=case, seed=seed, out=where, max_duration=duration)
    run(spec, load_config())
    bags = sorted(where.glob("**/metadata.yaml"))
    if not bags:
        raise EventsError(f"the trial wrote no bag under {where}")
    return bags[0].parent


def main(argv: list[str] | None = None) -> int:
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("bag", nargs="?", type=Path, help="a trial's bag directory (else --controller runs one)")
    cli.add_argument("--controller", default="P+HC")
    cli.add_argument("--case", default="i")
    cli.add_argument("--duration", type=float, default=10.0, help="s of trial when running one")
    cli.add_argument("--seed", type=int, default=0)
    cli.add_argument("--offset", type=float, default=1.2, help="simulated s before the first sample")
    cli.add_argument("--out", type=Path, default=None, help="events file (default: stdout)")
    args = cli.parse_args(argv)
    out: IO[str] = args.out.open("w") if args.out else sys.stdout
    try:
        if args.bag is not None:
            n = bag_events(args.bag, args.offset, out)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                bag = run_trial(args.controller, args.case, args.duration, args.seed, Path(tmp))
                n = bag_events(bag, args.offset, out)
    except (EventsError, OSError) as exc:
        print(f"twin_events: {exc}", file=sys.stderr)
        return 1
    finally:
        if args.out:
            out.close()
    print(f"twin_events: {n} events", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
