"""What a trial records about itself, each made by one factory: its id, its bag's metadata, its result.json."""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path

from snake_core import __version__
from snake_core.config import SnakeConfig
from snake_core.names import trial_slug
from snake_core.provenance import provenance

RESULT_SCHEMA = 1
RESULT_FILE = "result.json"


class ResultError(Exception):
    """result.json could not be written or read."""


def software_version() -> str:
    """The package version, with the git commit when run from a checkout."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{__version__}+g{rev}" if rev else __version__


def utc_now() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True)
class TrialId:
    """Which trial: controller, case and seed. ``name`` is its folder's and its records' name."""

    controller: str
    case: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.controller}_{self.case}_s{self.seed:04d}"

    @property
    def folder(self) -> str:
        """The trial folder's name, a slug a shell needs no quotes for ('p-bc-a_i_s0000'); records keep ``name``."""
        return trial_slug(self.controller, self.case, self.seed)

    def __str__(self) -> str:
        return self.name


def trial_id(controller: str, case: str, seed: int) -> TrialId:
    """The one factory of trial ids."""
    return TrialId(str(controller), str(case), int(seed))


def bag_metadata(
    ident: TrialId,
    config: SnakeConfig,
    *,
    hardware: str,
    runner: str,
    started_at: str | None = None,
    config_dir: Path | None = None,
) -> dict[str, str]:
    """The trial's record in its bag (MCAP metadata ``trial``; docs/interfaces.md), every value a string.

    With the provenance of contract 3 (snake_core.provenance): the resolved config and its digest, the
    code version, package versions and seeds, so the analysis never needs the shipped config.
    """
    return {
        **provenance(config, config_dir, {"trial": ident.seed}),
        "trial_id": ident.name,
        "controller": ident.controller,
        "case": ident.case,
        "seed": str(ident.seed),
        "hardware": hardware,
        "runner": runner,
        "config_digest": config.digest(),
        "software_version": software_version(),
        "started_at": started_at or utc_now(),
    }


@dataclass
class TrialResult:
    """The contents of result.json (docs/interfaces.md)."""

    trial_id: str
    controller: str
    case: str
    seed: int
    hardware: str
    outcome: str
    reason: str
    duration: float
    distance: float
    stalls: int
    started_at: str
    config_digest: str
    software_version: str
    bag: str = "bag"
    schema: int = RESULT_SCHEMA
    initial_shape: list[float] | None = None
    wall_time: float | None = None
    fault: str = ""  # the diagnostics fault code (contract 1) when a fault ended the trial

    def write(self, trial_dir: Path) -> Path:
        """Atomically: a reader sees the old file or the whole new one, never half; ResultError if it cannot."""
        path = trial_dir / RESULT_FILE
        tmp = path.with_suffix(".json.tmp")
        try:
            trial_dir.mkdir(parents=True, exist_ok=True)
            with tmp.open("w", encoding="utf-8") as f:
                f.write(json.dumps(asdict(self), indent=2) + "\n")
                f.flush()
                os.fsync(f.fileno())
            tmp.replace(path)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)  # a half-written temporary is no result either
            raise ResultError(f"cannot write {path}: {exc.strerror or exc}") from exc
        return path

    @classmethod
    def read(cls, trial_dir: Path) -> TrialResult:
        path = trial_dir / RESULT_FILE
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            return cls(**{k: v for k, v in data.items() if k in cls.__dataclass_fields__})
        except (OSError, ValueError, TypeError) as exc:
            raise ResultError(f"cannot read {path}: {exc}") from exc


def make_result(
    ident: TrialId,
    config: SnakeConfig,
    *,
    hardware: str,
    outcome: str,
    reason: str,
    started_at: str,
    duration: float = 0.0,
    distance: float = 0.0,
    stalls: int = 0,
    initial_shape: list[float] | None = None,
    wall_time: float | None = None,
    bag: str = "bag",
    fault: str = "",
) -> TrialResult:
    """The one factory of trial results (the engine's, and the launcher's when no supervisor wrote one)."""
    return TrialResult(
        trial_id=ident.name,
        controller=ident.controller,
        case=ident.case,
        seed=ident.seed,
        hardware=hardware,
        outcome=outcome,
        reason=reason,
        duration=float(duration),
        distance=float(distance),
        stalls=int(stalls),
        started_at=started_at,
        config_digest=config.digest(),
        software_version=software_version(),
        bag=bag,
        initial_shape=initial_shape,
        wall_time=wall_time,
        fault=fault,
    )
