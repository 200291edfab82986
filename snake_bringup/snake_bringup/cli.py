"""The ``snake`` command: subcommands are entry points in the ``snake.commands`` group, like ros2cli verbs."""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points
from typing import Protocol

from snake_core.config import ConfigError

GROUP = "snake.commands"


class Command(Protocol):
    """What a subcommand module provides."""

    HELP: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def main(self, args: argparse.Namespace) -> int: ...


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snake",
        description="Run, record and analyse trials of the vertical-bending snake robot.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        try:
            module = ep.load()
        except Exception as exc:  # one broken plugin must not take the whole command down
            print(f"snake: subcommand {ep.name!r} ({ep.value}) is unavailable: {exc}", file=sys.stderr)
            continue
        sub = subparsers.add_parser(ep.name, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(_command=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._command.main(args))
    except ConfigError as exc:
        print(f"snake {args.command}: config error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"snake {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
