"""``snake config check|show|export-params``: validate the config, print what it loads to, export ROS parameters."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from snake_core.argtypes import existing_dir, name
from snake_core.config import ConfigError, check_file, config_dir, load_config, read_yaml, to_plain

HELP = "validate the config files (check), print the loaded values in SI units (show), or export ROS parameters"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    check = sub.add_parser(
        "check",
        help="validate files; with none, the whole config directory",
        description="Validate config files. Exit 0 when valid, 2 naming the file and key otherwise.",
    )
    check.add_argument(
        "files",
        nargs="*",
        type=Path,
        metavar="FILE",
        help="YAML files to check (default: every file in the config directory)",
    )
    check.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    show = sub.add_parser(
        "show",
        help="print the loaded config in SI units",
        description="Print every section as loaded, with units converted to SI.",
    )
    show.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    show.add_argument("section", nargs="?", default=None, type=name, help="only this section (robot, motors, ...)")
    export = sub.add_parser(
        "export-params",
        help="write the ROS parameters of the controller node and the supervisor as a --params-file YAML",
        description="Write the controller's gains and the trial's end rules, from the config, as the YAML that "
        "`ros2 run ... --ros-args --params-file FILE` reads (docs/controllers.md).",
    )
    export.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    export.add_argument(
        "--controller", default=None, type=name, help="registered controller name (default: controllers.default)"
    )
    export.add_argument("-o", "--output", type=Path, default=None, help="file to write (default: standard output)")


def _validate_controllers(config_dir_: Path | None) -> None:
    from snake_controllers.registry import validate_params

    validate_params(load_config(config_dir_))


def _export_params(args: argparse.Namespace) -> int:
    from snake_controllers import registry
    from snake_controllers.params import node_parameters

    config = load_config(args.config_dir)
    name = args.controller or config.controllers.default
    try:
        text = node_parameters(config, name)
    except registry.RegistryError as exc:
        print(f"snake config export-params: {exc}", file=sys.stderr)
        return 2
    if args.output is None:
        print(text, end="")
        return 0
    try:
        args.output.write_text(text)
    except OSError as exc:
        print(f"snake config export-params: cannot write {args.output}: {exc.strerror}", file=sys.stderr)
        return 2
    print(f"wrote the parameters of {name} to {args.output}")
    return 0


def main(args: argparse.Namespace) -> int:
    if args.action == "export-params":
        return _export_params(args)
    if args.action == "show":
        config = load_config(args.config_dir)
        plain = to_plain(config)
        if args.section:
            if args.section not in plain:
                print(f"snake config show: no section {args.section!r}; sections: {', '.join(plain)}", file=sys.stderr)
                return 2
            plain = {args.section: plain[args.section]}
        print(f"# config directory: {args.config_dir or config_dir()}  digest: {config.digest()}")
        print(yaml.safe_dump(plain, sort_keys=False), end="")
        return 0
    if args.files:
        for path in args.files:
            sections = check_file(path)
            if "controllers" in read_yaml(path):
                from snake_controllers.registry import validate_controller_section

                validate_controller_section(path)
            print(f"{path}: ok ({', '.join(sections) or 'empty'})")
        return 0
    directory = args.config_dir
    config = load_config(directory)
    _validate_controllers(directory)
    print(f"{directory or config_dir()}: ok, every section valid (digest {config.digest()})")
    return 0


__all__ = ["HELP", "ConfigError", "add_arguments", "main"]
