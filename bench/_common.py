"""Shared plumbing of the bench scripts: figures in the results.json shape, and the --json handshake."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

Figures = dict[str, dict[str, Any]]


def figure(value: float, unit: str, goal: str = "") -> dict[str, Any]:
    """One figure as results.json stores it."""
    return {"value": float(value), "unit": unit, "goal": goal}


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
        print(f"  {key:<52} {fig['value']:>12.4g} {fig['unit']}{goal}")
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=1))
    sys.stdout.flush()
