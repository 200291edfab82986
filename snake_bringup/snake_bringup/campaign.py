"""A campaign: controllers x cases x trials on the twin, in parallel processes or on Ray, resumable, then analysed."""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, TextIO

from snake_bringup.engine import TrialResult
from snake_bringup.inprocess import TrialSpec, run_trial
from snake_core.config import SnakeConfig, load_config
from snake_core.config.overrides import Vary, sample_overrides


class CampaignError(Exception):
    """The campaign cannot run as asked (nothing to run, output in the way)."""


@dataclass(frozen=True)
class Trial:
    """One trial to run: its spec and the config overrides it runs with (dotted keys, contract 5)."""

    spec: TrialSpec
    overrides: Mapping[str, Any] = field(default_factory=dict)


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


@lru_cache(maxsize=64)
def _config(config_dir: str | None, overrides: str) -> SnakeConfig:
    """A warm worker loads each distinct config once, not once per trial (half a second on a loaded machine)."""
    return load_config(Path(config_dir) if config_dir else None, overrides=json.loads(overrides))


def _run_one(spec: TrialSpec, config_dir: str | None, overrides: Mapping[str, Any] | None = None) -> TrialResult:
    config = _config(config_dir, json.dumps(dict(overrides or {}), sort_keys=True))
    if spec.trial_dir.exists():
        shutil.rmtree(spec.trial_dir)  # a half-written trial from an interrupted campaign
    return run_trial(spec, config)


def _exit_with(parent: int) -> None:
    """Ends this worker once its campaign process is gone: a campaign killed by SIGKILL (or by a test's
    timeout) runs no clean-up, and its workers would go on running trials nobody will collect."""
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(3)


def _warm(parent: int) -> None:
    """A pool worker's start: the heavy imports (MuJoCo, rclpy's serialiser, the controllers) happen once."""
    threading.Thread(target=_exit_with, args=(parent,), name="parent-watch", daemon=True).start()
    import snake_controllers.registry
    import snake_hw.twin.twin  # noqa: F401

    snake_controllers.registry.names()


def _local(trials: list[Trial], jobs: int, cfg: str | None) -> Iterator[tuple[Trial, TrialResult]]:
    """Trials on this machine's cores; each result as soon as its trial ends."""
    if jobs <= 1:
        for t in trials:
            yield t, _run_one(t.spec, cfg, t.overrides)
        return
    # spawn, not fork: each worker builds its own MuJoCo model and imports rclpy's serialiser afresh;
    # the workers live for the whole campaign, so that happens once per worker, not per trial
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_warm, initargs=(os.getpid(),)) as pool:
        futures: dict[Future[TrialResult], Trial] = {pool.submit(_run_one, t.spec, cfg, t.overrides): t for t in trials}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                try:
                    result = future.result()
                except BrokenProcessPool as exc:
                    raise CampaignError(
                        f"a worker process died ({exc}); the finished trials are kept: run the same command to resume"
                    ) from exc
                yield futures[future], result


def _ray(trials: list[Trial], address: str, cfg: str | None) -> Iterator[tuple[Trial, TrialResult]]:
    """Trials as Ray tasks on the cluster at ``address`` ('auto', 'ray://host:port'); results as they end.

    Ray keeps its worker processes between tasks, so a worker imports once and runs many trials. The
    trials write their bags under spec.out on the node that runs them: on a cluster that folder must
    be on a file system every node shares (docs/sweeps.md).
    """
    import ray

    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    remote = ray.remote(num_cpus=1, max_retries=1)(_run_one)
    refs = {remote.remote(t.spec, cfg, dict(t.overrides)): t for t in trials}
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            yield refs[ref], ray.get(ref)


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
    specs: Sequence[TrialSpec | Trial],
    jobs: int = 1,
    config_dir: Path | None = None,
    on_done: Callable[[Done], None] | None = None,
    ray_address: str | None = None,
) -> list[TrialResult]:
    """Run every trial not already finished, ``jobs`` at a time (or on Ray); returns all results in plan order."""
    if not specs:
        raise CampaignError("nothing to run: no controllers, cases or trials")
    trials = [t if isinstance(t, Trial) else Trial(t) for t in specs]
    results: dict[str, TrialResult] = {}
    todo = []
    for trial in trials:
        earlier = finished(trial.spec)
        if earlier is not None:
            results[str(trial.spec.trial_dir)] = earlier
            if on_done is not None:
                on_done(Done(earlier, True))
        else:
            todo.append(trial)
    cfg = str(config_dir) if config_dir is not None else None
    if todo:
        # results arrive in the order trials end, keyed by folder (a sweep repeats trial ids per point)
        stream = _ray(todo, ray_address, cfg) if ray_address else _local(todo, jobs, cfg)
        for trial, result in stream:
            results[str(trial.spec.trial_dir)] = result
            if on_done is not None:
                on_done(Done(result, False))
    return [results[str(t.spec.trial_dir)] for t in trials]


def varied(specs: Iterable[TrialSpec], varies: Sequence[Vary]) -> list[Trial]:
    """Each trial with the --vary keys drawn for its seed (every controller and case of a seed alike)."""
    return [Trial(s, sample_overrides(varies, s.seed)) for s in specs]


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
