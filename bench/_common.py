"""Shared plumbing of the bench scripts: figures in the results.json shape, and the --json handshake."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

Figures = dict[str, dict[str, Any]]


def figure(
    value: float, unit: str, goal: str = "", floor: float | None = None, ratio: float | None = None
) -> dict[str, Any]:
    """One figure as results.json stores it; a speed figure also keeps its floor and the ratio to it."""
    out: dict[str, Any] = {"value": float(value), "unit": unit, "goal": goal}
    if floor is not None:
        out["floor"] = float(floor)
    if ratio is not None:
        out["ratio"] = float(ratio)
    return out


def machine() -> dict[str, Any]:
    """What ran the bench: CPU, cores, load (1, 5, 15 min) and versions; timings on a shared machine need it."""
    import os
    import platform

    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": model or platform.processor(),
        "cores": os.cpu_count(),
        "loadavg": [round(x, 2) for x in os.getloadavg()],
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def main(
    run: Callable[[argparse.Namespace], Figures],
    description: str,
    extra: Callable[[argparse.ArgumentParser], None] | None = None,
) -> None:
    """Run a bench: print each figure, and write them as JSON where run_all asks."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument("--quick", action="store_true", help="a shorter run, for a smoke test")
    if extra is not None:
        extra(parser)
    args = parser.parse_args()
    figures = run(args)
    for key, fig in figures.items():
        goal = f"   (goal: {fig['goal']})" if fig["goal"] else ""
        vs = f"   floor {fig['floor']:.4g}, ratio {fig['ratio']:.3f}" if "ratio" in fig else ""
        print(f"  {key:<52} {fig['value']:>12.4g} {fig['unit']}{vs}{goal}")
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=1))
    sys.stdout.flush()
