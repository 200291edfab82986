"""One trial on disk (docs/interfaces.md): locate its bag and result.json, and analyse it."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from snake_analysis.bag import BagError, read_bag
from snake_analysis.forces import ReactionForces, reaction_forces
from snake_analysis.metrics import Constants, performance
from snake_analysis.stats import FrameStats, frame_stats
from snake_analysis.timeline import Frames, TimelineError, align
from snake_core.profile import Profile, ProfileError


class TrialError(Exception):
    """A trial directory, its result.json or its bag cannot be analysed; the message names the file."""


@dataclass(frozen=True)
class TrialMetrics:
    """One trial's row of the metrics table (SI units; NaN where not computable)."""

    trial_id: str
    controller: str
    case: str
    seed: int
    outcome: str  # "success", "failure", "aborted" or "" without result.json
    success: float  # 1.0, 0.0, NaN without result.json (S3.1.1)
    clearance: float  # m (S3.1.2)
    max_torque: float  # N*m (S3.1.3)
    max_total_current: float  # A (S3.1.4)
    propulsion: float  # N (S4.1)
    energy: float  # J (S4.2)
    stalls: int  # result.json's count, else overload trips in the bag
    stall_events: int  # overload trips seen in the bag
    duration: float  # s, result.json's duration (NaN without it)
    span: float  # s, the analysed span of frames
    frames: int
    path: str
    notes: str  # "; "-joined
    constants_from: str = ""  # "bag" (its recorded config) or "shipped config" (a bag without provenance)
    config_digest: str = ""  # of the config the trial ran with (bag metadata, else result.json)
    git_describe: str = ""  # code version that recorded the trial ("" when not recorded)
    seeds: str = ""  # JSON object of the recorded seeds ("" when not recorded)
    torque_constant: float = math.nan  # N*m/A, the k_tau the metrics used

    @staticmethod
    def columns() -> list[str]:
        return [f.name for f in fields(TrialMetrics)]

    def row(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class TrialAnalysis:
    """A trial's metrics with the frames, reaction forces and S3.3 per-frame data behind them."""

    metrics: TrialMetrics
    frames: Frames
    forces: ReactionForces | None
    stats: FrameStats
    profile: Profile | None = None
    constants: Constants | None = None
    provenance: dict[str, str] = field(default_factory=dict)  # the bag's custom_data


@dataclass(frozen=True)
class TrialPaths:
    directory: Path
    bag: Path
    result: Path | None


def locate(path: Path) -> TrialPaths:
    """A trial directory (holding result.json) or a bag directory (holding metadata.yaml)."""
    path = Path(path)
    if not path.exists():
        raise TrialError(f"{path}: no such file or directory")
    if path.is_file() and path.name in ("result.json", "metadata.yaml"):
        path = path.parent
    if (path / "result.json").is_file():
        result = read_result(path / "result.json")
        bag = path / str(result.get("bag", "bag"))
        if not (bag / "metadata.yaml").is_file():
            raise TrialError(
                f"{bag / 'metadata.yaml'}: missing; result.json names bag {str(result.get('bag', 'bag'))!r}"
            )
        return TrialPaths(path, bag, path / "result.json")
    if (path / "metadata.yaml").is_file():
        beside = path.parent / "result.json"
        return TrialPaths(path.parent, path, beside if beside.is_file() else None)
    raise TrialError(f"{path}: neither a trial directory (result.json) nor a bag directory (metadata.yaml)")


def read_result(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise TrialError(f"{path}: unreadable ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise TrialError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from exc
    if not isinstance(data, dict):
        raise TrialError(f"{path}: expected a JSON object, found {type(data).__name__}")
    return data


def _num(value: Any, default: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


_CONSTANTS: list[Constants] = []

NO_PROVENANCE = "recorded before provenance: analysed with the shipped config's constants"


def default_constants() -> Constants:
    """Constants from the shipped config, loaded once per process."""
    if not _CONSTANTS:
        _CONSTANTS.append(Constants.from_config())
    return _CONSTANTS[0]


def custom_data(bag_dir: Path) -> dict[str, str]:
    """The bag's metadata.yaml custom_data (the recorder's trial metadata and provenance); {} when none."""
    import yaml

    try:
        # the C loader when PyYAML has it: a recorded config in custom_data makes the file long
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        doc = yaml.load((bag_dir / "metadata.yaml").read_text(encoding="utf-8"), Loader=loader)
        raw = doc["rosbag2_bagfile_information"].get("custom_data") or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as exc:
        raise TrialError(f"{bag_dir / 'metadata.yaml'}: not a readable rosbag2 metadata.yaml ({exc})") from exc
    return {str(k): str(v) for k, v in raw.items()} if isinstance(raw, dict) else {}


def recorded_constants(bag_dir: Path, meta: dict[str, str]) -> tuple[Constants, str | None]:
    """The constants of the config the bag was recorded with; the shipped config's and a warning without one."""
    from snake_core.config import ConfigError
    from snake_core.provenance import CONFIG_YAML, ProvenanceError, recorded_config

    if not meta.get(CONFIG_YAML):
        return default_constants(), f"{bag_dir}: {NO_PROVENANCE}"
    try:
        return Constants.of(recorded_config(meta, str(bag_dir / "metadata.yaml"))), None
    except (ProvenanceError, ConfigError) as exc:
        return default_constants(), f"{exc}: analysed with the shipped config's constants"


def load_trial(path: Path, constants: Constants | None = None) -> TrialAnalysis:
    """Analyse one trial or bag directory; raises TrialError naming the bad file.

    The robot constants (k_tau, supply voltage, wheel radius, friction, link length and mass) come from
    the config recorded in the bag; ``constants`` overrides them (tests, benchmarks). A bag without a
    recorded config is analysed with the shipped config and a warning in its notes.
    """
    where = locate(path)
    result = read_result(where.result) if where.result is not None else {}
    meta = custom_data(where.bag)
    notes: list[str] = []
    if constants is not None:
        k, source = constants, "caller"
    else:
        k, warning = recorded_constants(where.bag, meta)
        source = "bag" if warning is None else "shipped config"
        if warning is not None:
            notes.append(warning)
    try:
        bag = read_bag(where.bag)
        frames = align(bag)
    except (BagError, TimelineError) as exc:
        raise TrialError(str(exc)) from exc
    if where.result is None:
        notes.append(f"{where.directory / 'result.json'} missing: success, stalls and duration unknown")
    profile: Profile | None = None
    if bag.terrain is not None:
        try:
            profile = Profile(bag.terrain.x, bag.terrain.z)
        except ProfileError as exc:
            notes.append(f"/terrain unusable ({exc})")
    rf = None
    if profile is not None and frames.has.get("tracking") and frames.has.get("forces"):
        rf = reaction_forces(frames, profile, k.friction)
    perf = performance(bag, frames, profile, rf, k)
    st = frame_stats(frames, rf, k.torque_constant) if rf is not None else _empty_stats(frames)
    status = bag.status
    outcome = str(result.get("outcome", ""))
    success = (1.0 if outcome == "success" else 0.0) if where.result is not None else math.nan
    metrics = TrialMetrics(
        trial_id=str(result.get("trial_id", status.trial_id if status else where.directory.name)),
        controller=str(result.get("controller", status.controller if status else "?")),
        case=str(result.get("case", status.case_name if status else "?")),
        seed=int(_num(result.get("seed"), -1)),
        outcome=outcome,
        success=success,
        clearance=perf.clearance,
        max_torque=perf.max_torque,
        max_total_current=perf.max_total_current,
        propulsion=perf.propulsion,
        energy=perf.energy,
        stalls=int(_num(result.get("stalls"), perf.stall_events)),
        stall_events=perf.stall_events,
        duration=_num(result.get("duration"), math.nan),
        span=perf.span,
        frames=perf.frames,
        path=str(where.directory),
        notes="; ".join([*notes, *perf.notes]),
        constants_from=source,
        config_digest=meta.get("config_digest", str(result.get("config_digest", ""))),
        git_describe=meta.get("git_describe", ""),
        seeds=meta.get("seeds", ""),
        torque_constant=k.torque_constant,
    )
    return TrialAnalysis(metrics, frames, rf, st, profile, k, meta)


def _empty_stats(frames: Frames) -> FrameStats:
    import numpy as np

    nan = np.full(frames.n, np.nan)
    return FrameStats(nan, nan, nan, nan, nan, nan, nan, nan, np.zeros(frames.n, dtype=bool), nan)


def analyze_trial(path: Path, constants: Constants | None = None) -> TrialMetrics:
    """The metrics of one trial directory or bag directory."""
    return load_trial(path, constants).metrics
