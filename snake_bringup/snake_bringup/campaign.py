"""A campaign: controllers x cases x trials on the twin, in parallel processes, resumable, then analysed."""

from __future__ import annotations

import multiprocessing
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from snake_bringup.engine import TrialResult
from snake_bringup.inprocess import TrialSpec, run_trial
from snake_core.config import SnakeConfig, load_config


class CampaignError(Exception):
    """The campaign cannot run as asked (nothing to run, output in the way)."""


@dataclass(frozen=True)
class Done:
    """One finished trial: its result, and whether it ran now or was found from an earlier run."""

    result: TrialResult
    resumed: bool


def plan(
    controllers: Iterable[str],
    cases: Iterable[str],
    trials: int,
    out: Path,
    seed_base: int = 0,
    max_duration: float = 0.0,
) -> list[TrialSpec]:
    """Every trial, seed by seed, cases and controllers interleaved so the ETA is honest early on."""
    if trials < 1:
        raise CampaignError(f"--trials must be at least 1, not {trials}")
    return [
        TrialSpec(controller, case, seed_base + k, out, max_duration=max_duration)
        for k in range(trials)
        for case in cases
        for controller in controllers
    ]


def finished(spec: TrialSpec) -> TrialResult | None:
    """The earlier result of this trial if it completed (an aborted or half-written trial runs again)."""
    path = spec.trial_dir / "result.json"
    if not path.is_file():
        return None
    try:
        result = TrialResult.read(spec.trial_dir)
    except (ValueError, TypeError, KeyError):
        return None
    if result.outcome == "aborted" or not (spec.trial_dir / result.bag / "metadata.yaml").is_file():
        return None
    return result


def _run_one(spec: TrialSpec, config_dir: str | None) -> TrialResult:
    config = load_config(Path(config_dir) if config_dir else None)
    if spec.trial_dir.exists():
        shutil.rmtree(spec.trial_dir)  # a half-written trial from an interrupted campaign
    return run_trial(spec, config)


def _clock(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """A one-line progress bar with an ETA on a terminal; one line per trial otherwise (CI logs)."""

    def __init__(self, total: int, stream: TextIO = sys.stderr) -> None:
        self.total = total
        self.done = 0
        self.ran = 0
        self.start = time.monotonic()
        self.stream = stream
        self.tty = stream.isatty()

    def update(self, item: Done) -> None:
        self.done += 1
        if not item.resumed:
            self.ran += 1
        elapsed = time.monotonic() - self.start
        remaining = self.total - self.done
        eta = elapsed / self.ran * remaining if self.ran else 0.0
        r = item.result
        width = 30
        filled = int(width * self.done / self.total)
        bar = "#" * filled + "." * (width - filled)
        tag = "resumed" if item.resumed else f"{r.outcome}: {r.reason}"
        line = f"[{bar}] {self.done}/{self.total} elapsed {_clock(elapsed)} ETA {_clock(eta)}  {r.trial_id} {tag}"
        if self.tty:
            self.stream.write("\r\x1b[2K" + line[:160])
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def run_campaign(
    specs: list[TrialSpec],
    jobs: int = 1,
    config_dir: Path | None = None,
    on_done: Callable[[Done], None] | None = None,
) -> list[TrialResult]:
    """Run every trial not already finished, ``jobs`` at a time; returns all results in plan order."""
    if not specs:
        raise CampaignError("nothing to run: no controllers, cases or trials")
    results: dict[str, TrialResult] = {}
    todo = []
    for spec in specs:
        earlier = finished(spec)
        if earlier is not None:
            results[spec.trial_id] = earlier
            if on_done is not None:
                on_done(Done(earlier, True))
        else:
            todo.append(spec)
    cfg = str(config_dir) if config_dir is not None else None
    if jobs <= 1:
        for spec in todo:
            result = _run_one(spec, cfg)
            results[spec.trial_id] = result
            if on_done is not None:
                on_done(Done(result, False))
    else:
        # spawn, not fork: each worker builds its own MuJoCo model and imports rclpy's serialiser afresh
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            futures: dict[Future[TrialResult], TrialSpec] = {pool.submit(_run_one, spec, cfg): spec for spec in todo}
            pending = set(futures)
            while pending:
                for future in list(pending):
                    if future.done():
                        pending.discard(future)
                        result = future.result()
                        results[futures[future].trial_id] = result
                        if on_done is not None:
                            on_done(Done(result, False))
                time.sleep(0.05)
    return [results[s.trial_id] for s in specs]


def success_table(results: list[TrialResult], controllers: list[str], cases: list[str]) -> str:
    """Successes over trials per controller and case, as a Markdown table."""
    header = "| controller | " + " | ".join(cases) + " |"
    lines = [header, "|---|" + "---|" * len(cases)]
    for controller in controllers:
        cells = []
        for case in cases:
            group = [r for r in results if r.controller == controller and r.case == case]
            wins = sum(r.outcome == "success" for r in group)
            cells.append(f"{wins}/{len(group)}" if group else "-")
        lines.append(f"| {controller} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def outcome_reasons(results: list[TrialResult]) -> dict[str, int]:
    """How many trials ended by each rule."""
    counts: dict[str, int] = {}
    for r in results:
        counts[r.reason] = counts.get(r.reason, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: -kv[1]))


def default_controllers(config: SnakeConfig) -> list[str]:
    """The paper's eight, in its order, when they are registered."""
    from snake_controllers.registry import names

    order = ["P", "P+HC", "P+HC-tau", "P+BC(A)", "P+BC(B)", "P+BC(C)", "P+HC+AP(A)", "P+HC+AP(B)"]
    registered = names()
    return [n for n in order if n in registered] + [
        n for n in registered if n not in order and n in config.controllers.params
    ]
