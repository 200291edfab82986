"""The controller node's ROS parameters from config: what `snake config export-params` writes (ROS-free)."""

from __future__ import annotations

from typing import Any

from snake_controllers import registry
from snake_core.config import SnakeConfig
from snake_core.config.rosparams import param_specs, params_yaml
from snake_core.config.trial import TrialConfig

CONTROLLER_NODE = "controller"
SUPERVISOR_NODE = "trial_supervisor"
GAINS = "gains"
RULES = "rules"


def gain_parameters(config: SnakeConfig, name: str) -> dict[str, Any]:
    """``gains.<field>`` -> value (SI) of controller ``name``, validated by its Params schema."""
    cls = registry.load(name)
    return {s.name: s.value for s in param_specs(cls.Params, registry.params_for(config, name), GAINS)}


def rule_parameters(config: SnakeConfig) -> dict[str, Any]:
    """``rules.<field>`` -> value (SI) of the trial's end rules and start sequence (S2.2-S2.3)."""
    return {s.name: s.value for s in param_specs(TrialConfig, config.trial, RULES)}


def node_parameters(config: SnakeConfig, name: str) -> str:
    """The --params-file YAML for the controller node running ``name`` and for the trial supervisor."""
    return params_yaml(
        {
            CONTROLLER_NODE: {"controller": name, **gain_parameters(config, name)},
            SUPERVISOR_NODE: rule_parameters(config),
        }
    )
