"""Controller plugins: classes registered in the ``snake_controllers.controllers`` entry-point group."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any

from snake_core.config import ConfigError, SnakeConfig, load_dataclass, read_yaml

GROUP = "snake_controllers.controllers"


class RegistryError(Exception):
    """A controller is not registered, or its plugin cannot be loaded."""


@dataclass(frozen=True)
class Registered:
    """One registered controller: its name, where it comes from and its one-line description."""

    name: str
    value: str
    distribution: str
    description: str


_FOUND: dict[tuple[str, ...], dict[str, EntryPoint]] = {}


def _entry_points() -> dict[str, EntryPoint]:
    """The group's entry points, scanned once per import path (a scan reads every distribution: 50 ms)."""
    key = tuple(sys.path)
    found = _FOUND.get(key)
    if found is None:
        found = _FOUND[key] = {ep.name: ep for ep in entry_points(group=GROUP)}
    return dict(found)


def names() -> list[str]:
    """Registered controller names, in registration order of their packages."""
    return list(_entry_points())


def load(name: str) -> Any:
    """The controller class registered as ``name``."""
    eps = _entry_points()
    if name not in eps:
        raise RegistryError(f"no controller {name!r} is registered; registered: {', '.join(eps) or 'none'}")
    try:
        return eps[name].load()
    except Exception as exc:  # a broken third-party plugin must not take the listing down
        raise RegistryError(f"controller {name!r} ({eps[name].value}) failed to load: {exc}") from exc


def describe() -> list[Registered]:
    """Every registered controller with its description, for ``snake controllers``."""
    found = []
    for name, ep in _entry_points().items():
        dist = ep.dist.name if ep.dist is not None else "?"
        try:
            description = str(load(name).description)
        except RegistryError as exc:
            description = f"(cannot load: {exc})"
        found.append(Registered(name, ep.value, dist, description))
    return found


def params_for(config: SnakeConfig, name: str, file: str | Path | None = None) -> Any:
    """The validated parameters of controller ``name`` from ``controllers.params`` in config."""
    cls = load(name)
    data = config.controllers.params.get(name, {})
    origin = file or config.source("controllers")
    return load_dataclass(cls.Params, data, origin, f"controllers.params.{name}")


def validate_params(config: SnakeConfig, file: str | Path | None = None) -> None:
    """Check every entry of ``controllers.params`` against its plugin; raise ConfigError on the first fault."""
    origin = str(file or config.source("controllers"))
    registered = names()
    for name in config.controllers.params:
        if name not in registered:
            raise ConfigError(
                origin, f"controllers.params.{name}", "an unregistered controller", "one of " + ", ".join(registered)
            )
        params_for(config, name, origin)
    if config.controllers.default not in registered:
        raise ConfigError(
            origin, "controllers.default", repr(config.controllers.default), "one of " + ", ".join(registered)
        )


def validate_controller_section(path: Path) -> None:
    """Validate the ``controllers`` section of one file on its own."""
    from snake_core.config.controllers import ControllersConfig

    section = load_dataclass(ControllersConfig, read_yaml(path)["controllers"], path, "controllers")
    registered = names()
    for name, data in section.params.items():
        if name not in registered:
            raise ConfigError(
                str(path), f"controllers.params.{name}", "an unregistered controller", "one of " + ", ".join(registered)
            )
        load_dataclass(load(name).Params, data, path, f"controllers.params.{name}")
