"""``snake controllers``: every registered controller plugin with its one-line description and package."""

from __future__ import annotations

import argparse
import json

from snake_controllers.registry import describe

HELP = "list the registered controllers (entry-point group snake_controllers.controllers)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the list as JSON")


def main(args: argparse.Namespace) -> int:
    found = describe()
    if args.json:
        print(json.dumps([r.__dict__ for r in found], indent=1, ensure_ascii=False))
        return 0
    if not found:
        print("no controllers registered")
        return 1
    width = max(len(r.name) for r in found)
    dist_width = max(len(r.distribution) for r in found)
    for r in found:
        print(f"{r.name:<{width}}  {r.distribution:<{dist_width}}  {r.description}")
    return 0
