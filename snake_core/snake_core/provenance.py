"""What a bag records about how it was made: the resolved config, the code version, package versions, seeds."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import platform
import subprocess
import typing
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml

from snake_core import __version__
from snake_core.config import SnakeConfig, load_dataclass, to_plain

SCHEMA = 1

# custom_data keys (docs/interfaces.md, "Bag metadata"); every value is a string, as rosbag2 stores them
CONFIG_YAML = "config_yaml"
CONFIG_SHA256 = "config_sha256"
CONFIG_DIGEST = "config_digest"
CONFIG_DIR = "config_dir"
GIT_DESCRIBE = "git_describe"
GIT_DIRTY = "git_dirty"
VERSIONS = "package_versions"
SEEDS = "seeds"
PROVENANCE_SCHEMA = "provenance_schema"

# Distributions whose version changes what a trial does or how its bag reads.
PACKAGES = (
    "snake_core",
    "snake_ros",
    "snake_hw",
    "snake_controllers",
    "snake_analysis",
    "snake_bringup",
    "ros-jazzy-rclpy",
    "mujoco",
    "numpy",
    "scipy",
    "dynamixel-sdk",
    "pyserial",
    "mcap",
    "mcap-ros2-support",
    "rosbags",
)


class ProvenanceError(Exception):
    """A bag's provenance is absent, incomplete or does not match its own digest."""


def _tagged(obj: Any) -> Any:
    """to_plain, except that a quantity whose loader refuses a plain number is written with its SI unit."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            unit = f.metadata.get("unit")
            if f.metadata.get("unit_required") and unit:
                out[f.name] = _with_unit(value, unit)
            else:
                out[f.name] = _tagged(value)
        return out
    if isinstance(obj, (list, tuple)):
        return [_tagged(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _tagged(v) for k, v in obj.items()}
    return to_plain(obj)


def _with_unit(value: Any, unit: str) -> Any:
    if isinstance(value, (list, tuple)):
        return [_with_unit(v, unit) for v in value]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value != 0:
        return f"{float(value)!r} {unit}"  # repr round-trips the double exactly
    return value


def config_yaml(config: SnakeConfig) -> str:
    """The resolved config (every section, SI units) as YAML that the config loader reads back to the same values."""
    # libyaml's emitter when there is one: the same text as PyYAML's (the digest is of this text;
    # test_an_provenance checks both give it), at a fifth of the cost
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return str(yaml.dump(_tagged(config), Dumper=dumper, sort_keys=True, default_flow_style=None, width=120))


def sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@functools.cache
def git_describe(where: Path | None = None) -> tuple[str, bool]:
    """(``git describe --always --dirty``, dirty flag) of the checkout holding ``where``; ("unknown", False) outside one.

    Asked once per process: a campaign's thousand trials run one code version.
    """
    here = where or Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--tags"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown", False
    text = out.stdout.strip()
    if out.returncode != 0 or not text:
        return "unknown", False
    return text, text.endswith("-dirty")


@functools.cache
def _versions(names: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    out = [("python", platform.python_version())]
    for name in names:
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            out.append((name, "absent"))
    return tuple(out)


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed version of each distribution ("absent" when not installed) and of Python (looked up once)."""
    return dict(_versions(names))


def provenance(config: SnakeConfig, config_dir: Path | None, seeds: Mapping[str, int]) -> dict[str, str]:
    """Bag custom_data entries recording the trial's whole config, the code version, package versions and seeds.

    ``config_digest`` is ``config.digest()``, the short hash result.json carries; ``config_sha256`` is the
    full SHA-256 of ``config_yaml``, so a reader can check the YAML it got is the one recorded.
    """
    text = config_yaml(config)
    describe, dirty = git_describe()
    return {
        PROVENANCE_SCHEMA: str(SCHEMA),
        CONFIG_YAML: text,
        CONFIG_SHA256: sha256(text),
        CONFIG_DIGEST: config.digest(),
        CONFIG_DIR: str(config_dir) if config_dir is not None else "",
        GIT_DESCRIBE: f"{__version__}+{describe}" if describe != "unknown" else describe,
        GIT_DIRTY: "true" if dirty else "false",
        VERSIONS: json.dumps(package_versions(), sort_keys=True),
        SEEDS: json.dumps({str(k): int(v) for k, v in seeds.items()}, sort_keys=True),
    }


def config_from_yaml(text: str, source: str = "bag metadata") -> SnakeConfig:
    """The SnakeConfig a bag's ``config_yaml`` describes, validated like a config file (ConfigError names ``source``)."""
    data = yaml.safe_load(text)
    if not isinstance(data, dict):
        raise ProvenanceError(f"{source}: {CONFIG_YAML} is not a mapping of config sections")
    hints = typing.get_type_hints(SnakeConfig)
    missing = [name for name in hints if name not in data]
    if missing:
        raise ProvenanceError(f"{source}: {CONFIG_YAML} lacks the section(s) {', '.join(missing)}")
    return SnakeConfig(**{name: load_dataclass(hints[name], data[name], source, name) for name in hints})


def recorded_config(custom_data: Mapping[str, str], source: str = "bag metadata") -> SnakeConfig:
    """The config a bag was recorded with; ProvenanceError when it carries none or its digest does not match."""
    text = custom_data.get(CONFIG_YAML)
    if not text:
        raise ProvenanceError(f"{source}: no {CONFIG_YAML} (a bag recorded before provenance was added)")
    want = custom_data.get(CONFIG_SHA256, "")
    if want and sha256(text) != want:
        raise ProvenanceError(f"{source}: {CONFIG_YAML} does not match its {CONFIG_SHA256} {want[:12]}…")
    return config_from_yaml(text, source)


def seeds_of(custom_data: Mapping[str, str]) -> dict[str, int]:
    """The recorded seeds ({} when absent or unreadable)."""
    try:
        raw = json.loads(custom_data.get(SEEDS, "{}"))
    except json.JSONDecodeError:
        return {}
    return {str(k): int(v) for k, v in raw.items()} if isinstance(raw, dict) else {}
