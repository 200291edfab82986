"""The ``snake`` command: subcommands are entry points in the ``snake.commands`` group, like ros2cli verbs."""

from __future__ import annotations

import argparse
import sys
import typing
from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import Protocol

from snake_core.config import ConfigError
from snake_core.config._load import clip

GROUP = "snake.commands"
MAX_MESSAGE = 600  # argparse repeats bad values (invalid choice, unrecognized arguments): keep it short
INTERNAL_ERROR = 70  # EX_SOFTWARE: a bug of ours, reported in one line rather than a traceback


class SnakeParser(argparse.ArgumentParser):
    """An ArgumentParser whose error message stays short whatever was typed."""

    def error(self, message: str) -> typing.NoReturn:
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {clip(message, MAX_MESSAGE)}\n")


class Command(Protocol):
    """What a subcommand module provides."""

    HELP: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def main(self, args: argparse.Namespace) -> int: ...


@cache
def plugins(group: str) -> tuple[EntryPoint, ...]:
    """The entry points of a group, sorted by name; read once per process (scanning them costs ~50 ms)."""
    return tuple(sorted(entry_points(group=group), key=lambda e: e.name))


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``snake`` parser; with ``argv`` naming a subcommand, only that one's module is loaded.

    Each subcommand module imports what its arguments need, and some need the trial stack (about a
    second of imports): ``snake analyze`` should not pay for ``snake campaign``'s. Without a named
    subcommand (``--help``, a typo) every one is loaded, so the parser lists them all.
    """
    parser = SnakeParser(
        prog="snake",
        description="Run, record and analyse trials of the vertical-bending snake robot.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    found = plugins(GROUP)
    named = [ep for ep in found if argv and ep.name == argv[0]]
    if named and _add(subparsers, named[0]):
        return parser
    for ep in found:  # the named one did not load: the parser names the ones that do
        if ep not in named:
            _add(subparsers, ep)
    return parser


def _add(subparsers: argparse._SubParsersAction[SnakeParser], ep: EntryPoint) -> bool:
    """Register one subcommand; False (said on stderr) when its module does not load."""
    try:
        module = ep.load()
    except Exception as exc:  # one broken plugin must not take the whole command down
        print(f"snake: subcommand {ep.name!r} ({ep.value}) is unavailable: {exc}", file=sys.stderr)
        return False
    sub = subparsers.add_parser(ep.name, help=module.HELP, description=module.HELP)
    module.add_arguments(sub)
    sub.set_defaults(_command=module)
    return True


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns its exit code (2: bad input, named; 70: a bug of ours, in one line)."""
    try:
        args = build_parser(sys.argv[1:] if argv is None else argv).parse_args(argv)
    except SystemExit as exc:  # --help, or the parser's own clear error
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    name = f"snake {args.command}"
    try:
        return int(args._command.main(args))
    except ConfigError as exc:
        print(f"{name}: config error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a folder that cannot be created, a disk that is full
        where = f" ({clip(str(exc.filename), 200)})" if exc.filename else ""
        print(f"{name}: {exc.strerror or clip(str(exc), 300)}{where}", file=sys.stderr)
        return 1
    except Exception as exc:
        print(f"{name}: internal error, please report: {type(exc).__name__}: {clip(str(exc), 300)}", file=sys.stderr)
        return INTERNAL_ERROR


if __name__ == "__main__":
    raise SystemExit(main())
