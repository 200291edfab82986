"""``snake campaign``: the controllers x cases x trials study on the twin, in-process, then its analysis."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from snake_bringup.campaign import (
    CampaignError,
    Progress,
    default_controllers,
    outcome_reasons,
    plan,
    run_campaign,
    success_table,
    varied,
)
from snake_core.argtypes import NameList, duration, existing_dir, int_range, out_dir, positive_int, seed
from snake_core.argtypes import names as name_list
from snake_core.config import CASE_NAMES, SnakeConfig, load_config
from snake_core.config.overrides import OverrideError, Vary, check_keys, parse_vary

HELP = "run many twin trials in-process (resumable, parallel), then analyse them into a report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_selection_arguments(parser, "the paper's eight", list(CASE_NAMES))
    parser.add_argument(
        "--trials", type=positive_int, default=5, help="trials per controller and case, one seed each (default 5)"
    )
    parser.add_argument("--jobs", type=int_range(1, 1024), default=1, help="trials run in parallel (default 1)")
    parser.add_argument(
        "--out", type=out_dir, default=Path("runs/campaign"), help="campaign folder (default runs/campaign)"
    )
    parser.add_argument(
        "--seed-base", type=seed, default=0, help="seed of each controller and case's first trial (default 0)"
    )
    parser.add_argument(
        "--max-duration",
        type=duration,
        default=0.0,
        help="end each trial after this many seconds (default: trial.max_duration)",
    )
    add_run_arguments(parser)


def add_selection_arguments(parser: argparse.ArgumentParser, controllers: str, cases: list[str]) -> None:
    """--controllers and --cases, shared with `snake sweep` (defaults: what ``controllers`` says, ``cases``)."""
    parser.add_argument(
        "--controllers",
        type=name_list,
        nargs="+",
        action=NameList,
        default=None,
        help=f"controller names, comma- or space-separated (default: {controllers})",
    )
    parser.add_argument(
        "--cases",
        type=name_list,
        nargs="+",
        action=NameList,
        default=cases,
        help=f"cases, comma- or space-separated (default: {','.join(cases)})",
    )


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """--config-dir, --no-analysis, --vary and --ray-address, shared with `snake sweep`."""
    parser.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    parser.add_argument("--no-analysis", action="store_true", help="run the trials only")
    add_vary_arguments(parser)


def add_vary_arguments(parser: argparse.ArgumentParser) -> None:
    """--vary and --ray-address, shared with `snake sweep`."""
    parser.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="KEY=LO:HI",
        help="draw this config key uniformly in [LO, HI] per trial seed (units allowed: 1 mm:4 mm); "
        "KEY alone uses its documented range (sim.vary); repeatable (docs/sweeps.md)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        metavar="auto|ray://HOST:PORT",
        help="run the trials as tasks on this Ray cluster instead of the local pool (docs/sweeps.md)",
    )


def selection_problem(controllers: list[str], cases: list[str], ray_address: str | None) -> str:
    """'' if every controller is registered, every case known and the Ray address usable; else what is not."""
    from snake_controllers.registry import names

    unknown = [c for c in controllers if c not in names()]
    bad_cases = [c for c in cases if c not in CASE_NAMES]
    if unknown:
        return f"controllers {unknown} are not registered ({', '.join(names())})"
    if bad_cases:
        return f"cases {bad_cases} are not among {', '.join(CASE_NAMES)}"
    return check_ray_address(ray_address) if ray_address is not None else ""


def check_ray_address(address: str) -> str:
    """'' if ``address`` can name a Ray cluster (auto, ray://host:port, host:port), else what is wrong."""
    host, colon, port = address.removeprefix("ray://").rpartition(":")
    if address == "auto" or (colon and host and port.isdigit()):
        try:
            import ray  # noqa: F401
        except ImportError as exc:
            return f"--ray-address: Ray is not installed here ({exc}); it is in requirements.lock"
        return ""
    return f"--ray-address {address!r} is not 'auto', 'ray://HOST:PORT' or 'HOST:PORT'"


def parse_varies(texts: list[str], config: SnakeConfig, config_dir: Path | None, command: str) -> list[Vary] | None:
    """The --vary ranges, each key checked by loading the config at both ends; None (message printed) if bad."""
    from snake_core.config import ConfigError

    try:
        varies = [parse_vary(t, config.sim.vary) for t in texts]
        if varies:
            check_keys(varies, config_dir)
    except (OverrideError, ConfigError) as exc:
        print(f"snake {command}: --vary: {exc}", file=sys.stderr)
        return None
    return varies


def main(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir)

    controllers = args.controllers or default_controllers(config)
    problem = selection_problem(controllers, args.cases, args.ray_address)
    if problem:
        print(f"snake campaign: {problem}", file=sys.stderr)
        return 2
    varies = parse_varies(args.vary, config, args.config_dir, "campaign")
    if varies is None:
        return 2
    specs = varied(plan(controllers, args.cases, args.trials, args.out, args.seed_base, args.max_duration), varies)
    if varies:
        args.out.mkdir(parents=True, exist_ok=True)
        drawn = {t.spec.trial_id: dict(t.overrides) for t in specs}
        (args.out / "vary.json").write_text(json.dumps(drawn, indent=1, sort_keys=True) + "\n")
    print(
        f"snake campaign: {len(specs)} trials ({len(controllers)} controllers x {len(args.cases)} cases x {args.trials}) with {args.jobs} job(s) into {args.out}"
    )
    progress = Progress(len(specs))
    start = time.monotonic()
    try:
        results = run_campaign(
            specs, jobs=args.jobs, config_dir=args.config_dir, on_done=progress.update, ray_address=args.ray_address
        )
    except CampaignError as exc:
        print(f"\nsnake campaign: {exc}", file=sys.stderr)
        return 1
    wall = time.monotonic() - start
    table = success_table(results, controllers, args.cases)
    (args.out / "success.md").write_text(f"# Success (trials succeeded / run)\n\n{table}\n")
    print(f"\nsuccess per controller and case ({wall:.0f} s wall):\n{table}\n")
    for reason, count in outcome_reasons(results).items():
        print(f"  {count:4d}  {reason}")
    if args.no_analysis:
        return 0
    from snake_analysis.report import ReportError, analyze_folder

    try:
        report = analyze_folder(
            args.out,
            args.out / "analysis",
            on_skip=lambda path, why: print(f"  skipped {path}: {why}", file=sys.stderr),
        )
    except ReportError as exc:
        print(f"snake campaign: analysis failed: {exc}", file=sys.stderr)
        return 1
    print(f"\nreport: {report.markdown}  ({len(report.figures)} figures, {len(report.trials)} trials analysed)")
    return 0
