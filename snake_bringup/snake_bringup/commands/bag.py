"""``snake bag``: tools for trial bags; each subcommand is an entry point in the ``snake.bag_commands`` group.

Packages add a subcommand by naming a module (HELP, add_arguments, main, as for ``snake.commands``) in
that group, so ``export`` (snake_analysis) and ``repair``/``info`` (snake_bringup) live side by side.
"""

from __future__ import annotations

import argparse
import sys

HELP = "tools for trial bags: export time series (and more, one subcommand each)"
GROUP = "snake.bag_commands"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", metavar="SUBCOMMAND")
    sub.required = True
    from snake_bringup.cli import plugins

    for ep in plugins(GROUP):
        try:
            module = ep.load()
        except Exception as exc:  # one broken plugin must not take the group down
            print(f"snake bag: subcommand {ep.name!r} ({ep.value}) is unavailable: {exc}", file=sys.stderr)
            continue
        p = sub.add_parser(ep.name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_bag_command=module)


def main(args: argparse.Namespace) -> int:
    return int(args._bag_command.main(args))
