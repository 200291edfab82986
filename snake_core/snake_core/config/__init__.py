"""The one source of truth for the robot: YAML files under config/, loaded into frozen dataclasses."""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snake_core.config._load import ConfigError, load_dataclass, spec, to_plain
from snake_core.config._yaml import load_yaml_file, parse_yaml
from snake_core.config.controllers import ControllersConfig
from snake_core.config.hardware import FsrCalibration, MotorsConfig, NetworkConfig, SensorsConfig
from snake_core.config.robot import RobotConfig
from snake_core.config.sim import SimConfig
from snake_core.config.trackway import CASE_NAMES, CaseConfig, CasesConfig, TerrainConfig
from snake_core.config.trial import TrialConfig

__all__ = [
    "CASE_NAMES",
    "CaseConfig",
    "ConfigError",
    "SnakeConfig",
    "config_dir",
    "load_config",
    "load_dataclass",
    "parse_yaml",
    "spec",
    "to_plain",
]


@dataclass(frozen=True)
class SnakeConfig:
    """Every section; each YAML file under config/ holds one or more of these top-level keys."""

    robot: RobotConfig = spec()
    motors: MotorsConfig = spec()
    sensors: SensorsConfig = spec()
    network: NetworkConfig = spec()
    fsr_calibration: FsrCalibration = spec()
    controllers: ControllersConfig = spec()
    terrain: TerrainConfig = spec()
    cases: CasesConfig = spec()
    trial: TrialConfig = spec()
    sim: SimConfig = spec()

    def case(self, name: str) -> CaseConfig:
        return self.cases.get(name)

    def source(self, section: str) -> str:
        """The file a section was read from (what an error about its values names)."""
        sources: dict[str, str] = getattr(self, "_sources", {})
        return sources.get(section) or str(config_dir() / f"{section}.yaml")

    def digest(self) -> str:
        """A short hash of the loaded values, recorded with every trial."""
        text = json.dumps(to_plain(self), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


SECTIONS: tuple[str, ...] = tuple(SnakeConfig.__dataclass_fields__)


def config_dir() -> Path:
    """Where the shipped config lives: $SNAKE_CONFIG_DIR, the source tree, or the installed share dir."""
    env = os.environ.get("SNAKE_CONFIG_DIR")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        if (parent / "config" / "robot.yaml").is_file():
            return parent / "config"
        # an install prefix (colcon's install/snake_core, or /opt/ros/...): <prefix>/share/snake_core/config
        shared = parent / "share" / "snake_core" / "config"
        if (shared / "robot.yaml").is_file():
            return shared
    return Path(sys.prefix) / "share" / "snake_core" / "config"


def read_yaml(path: Path) -> dict[str, Any]:
    """One config file as a mapping of section name to raw data (strict: see _yaml)."""
    data = load_yaml_file(Path(path))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            str(path), "(top level)", type(data).__name__, "a mapping of section names: " + ", ".join(SECTIONS)
        )
    for key in data:
        if key not in SECTIONS:
            import difflib

            close = difflib.get_close_matches(str(key)[:60], SECTIONS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(str(path), str(key), "an unknown section", "the sections " + ", ".join(SECTIONS) + hint)
    return data


def load_sections(paths: list[Path]) -> dict[str, tuple[Path, Any]]:
    """Raw data of each section and the file it came from; a section in two files is an error."""
    found: dict[str, tuple[Path, Any]] = {}
    for path in paths:
        for key, value in read_yaml(path).items():
            if key in found:
                raise ConfigError(
                    str(path), key, f"a second definition (first in {found[key][0]})", "each section in one file"
                )
            found[key] = (path, value)
    return found


def _merge(base: Any, over: Any) -> Any:
    if isinstance(base, dict) and isinstance(over, dict):
        merged = dict(base)
        for key, value in over.items():
            merged[key] = _merge(base.get(key), value) if key in base else value
        return merged
    return over


def load_config(
    directory: Path | None = None,
    overlays: list[Path] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> SnakeConfig:
    """Load and validate every section from ``directory`` (default: config_dir()).

    ``overlays`` are YAML files whose keys replace the matching keys of the base, so a lab can keep
    its own calibration or a modified gain beside the shipped config. ``overrides`` are dotted keys
    (``{"sim.placement.jitter": "3 mm"}``, config/overrides.py) set in the raw data last, so each is
    validated like a value in a file.
    """
    base = directory or config_dir()
    paths = sorted(base.glob("*.yaml"))
    if not paths:
        raise ConfigError(str(base), "(directory)", "no *.yaml files", "a directory holding the config files")
    sections = load_sections(paths)
    for overlay in overlays or []:
        for key, value in read_yaml(overlay).items():
            origin = sections.get(key, (overlay, {}))[1]
            sections[key] = (overlay, _merge(origin, value))
    if overrides:
        from snake_core.config.overrides import apply_overrides

        sections = apply_overrides(sections, overrides)
    missing = [s for s in SECTIONS if s not in sections]
    if missing:
        raise ConfigError(
            str(base), missing[0], "no file defining it", "a file under the config directory with that section"
        )
    values: dict[str, Any] = {
        name: load_dataclass(_SECTION_TYPES[name], data, path, name) for name, (path, data) in sections.items()
    }
    config = SnakeConfig(**values)
    # not a field: the digest and `config show` describe values, not where they came from
    object.__setattr__(config, "_sources", {name: str(path) for name, (path, _) in sections.items()})
    return config


_SECTION_TYPES: dict[str, type] = {
    "robot": RobotConfig,
    "motors": MotorsConfig,
    "sensors": SensorsConfig,
    "network": NetworkConfig,
    "fsr_calibration": FsrCalibration,
    "controllers": ControllersConfig,
    "terrain": TerrainConfig,
    "cases": CasesConfig,
    "trial": TrialConfig,
    "sim": SimConfig,
}


def check_file(path: Path) -> list[str]:
    """Validate the sections one file holds; returns the section names it validated."""
    data = read_yaml(path)
    for name, value in data.items():
        load_dataclass(_SECTION_TYPES[name], value, path, name)
    return list(data)
