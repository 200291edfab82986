"""A sweep: a grid or random sample of config values (controller gains, twin ranges), trials x seeds each, resumable."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from snake_bringup.campaign import Done, Trial, plan, run_campaign
from snake_bringup.engine import TrialResult
from snake_core.config.overrides import Vary

MANIFEST = "sweep.json"
# The random sample draws its points from seeds far from any trial's, so a point's value and a
# trial's --vary draw never share a stream.
POINT_SEED_BASE = 1 << 30


class SweepError(Exception):
    """The sweep cannot run as asked (no ranges, both or neither of grid and samples, another sweep in the folder)."""


@dataclass(frozen=True)
class Point:
    """One set of swept values; its trials live under <out>/<id>/."""

    id: str
    overrides: dict[str, Any]


def points(varies: Sequence[Vary], grid: int = 0, samples: int = 0, sample_seed: int = 0) -> list[Point]:
    """Every combination of ``grid`` values per key, or ``samples`` points drawn uniformly in the ranges."""
    if not varies:
        raise SweepError("nothing to sweep: give at least one --vary KEY=LO:HI")
    keys = [v.key for v in varies]
    if len(set(keys)) != len(keys):
        raise SweepError(f"a key is swept twice: {', '.join(keys)}")
    if (grid > 0) == (samples > 0):
        raise SweepError("give either --grid N (values per key) or --samples N (random points), not both or neither")
    if grid > 0:
        combos = list(itertools.product(*(v.grid(grid) for v in varies)))
    else:
        combos = [tuple(v.sample(POINT_SEED_BASE + sample_seed + k) for v in varies) for k in range(samples)]
    width = max(3, len(str(len(combos) - 1)))
    return [Point(f"p{n:0{width}d}", dict(zip(keys, combo, strict=True))) for n, combo in enumerate(combos)]


def plan_sweep(
    pts: Sequence[Point],
    controllers: Sequence[str],
    cases: Sequence[str],
    trials: int,
    out: Path,
    seed_base: int = 0,
    max_duration: float = 0.0,
) -> list[Trial]:
    """Each point's campaign (controllers x cases x trials seeds) in its own folder, points interleaved by seed."""
    per_point = {p.id: plan(controllers, cases, trials, out / p.id, seed_base, max_duration) for p in pts}
    n = len(next(iter(per_point.values()))) if per_point else 0
    # seed by seed across points, so an interrupted sweep has covered every point a little
    return [Trial(per_point[p.id][k], p.overrides) for k in range(n) for p in pts]


def manifest(
    varies: Sequence[Vary],
    pts: Sequence[Point],
    controllers: Sequence[str],
    cases: Sequence[str],
    trials: int,
    seed_base: int,
    max_duration: float,
    mode: dict[str, int],
) -> dict[str, Any]:
    """What sweep.json records: enough to resume the sweep and to analyse it."""
    return {
        "format": 1,
        "varies": [asdict(v) for v in varies],
        **mode,
        "controllers": list(controllers),
        "cases": list(cases),
        "trials": trials,
        "seed_base": seed_base,
        "max_duration": max_duration,
        "points": [{"id": p.id, "overrides": p.overrides} for p in pts],
    }


def write_manifest(out: Path, content: dict[str, Any]) -> Path:
    """Write sweep.json, or check that the folder already holds this same sweep (then it resumes)."""
    path = out / MANIFEST
    if path.is_file():
        try:
            earlier = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SweepError(f"{path} is unreadable ({exc}); remove it or use another --out") from exc
        if earlier != json.loads(json.dumps(content)):
            raise SweepError(f"{out} holds a different sweep ({path}); use another --out to start a new one")
        return path
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(content, indent=1) + "\n")
    tmp.replace(path)
    return path


def read_manifest(out: Path) -> dict[str, Any]:
    path = out / MANIFEST
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: not a readable sweep manifest ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != 1 or "points" not in data:
        raise SweepError(f"{path}: not a sweep manifest of format 1")
    return data


def run_sweep(
    trials: Sequence[Trial],
    jobs: int = 1,
    config_dir: Path | None = None,
    on_done: Callable[[Done], None] | None = None,
    ray_address: str | None = None,
) -> list[TrialResult]:
    """Run the sweep's trials (skipping finished ones) on the local pool or on Ray."""
    return run_campaign(trials, jobs=jobs, config_dir=config_dir, on_done=on_done, ray_address=ray_address)
