"""What a trial records about itself: identity, software version, and the result.json it leaves behind."""

from __future__ import annotations

import datetime as dt
import json
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path

from snake_core import __version__

RESULT_SCHEMA = 1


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


def trial_id(controller: str, case: str, seed: int) -> str:
    return f"{controller}_{case}_s{seed:04d}"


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

    def write(self, trial_dir: Path) -> Path:
        trial_dir.mkdir(parents=True, exist_ok=True)
        path = trial_dir / "result.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(asdict(self), indent=2) + "\n")
        tmp.replace(path)  # atomic: a reader never sees half a file
        return path

    @classmethod
    def read(cls, trial_dir: Path) -> TrialResult:
        data = json.loads((trial_dir / "result.json").read_text())
        return cls(**{k: v for k, v in data.items() if k in cls.__dataclass_fields__})
