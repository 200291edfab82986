"""Config validation: the shipped files load; typos, wrong units and out-of-range values exit 2 naming the key."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_core.config import ConfigError, load_config, load_dataclass
from snake_core.config.robot import Wheels

SNAKE = str(Path(sys.executable).with_name("snake"))
CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def run_snake(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([SNAKE, *args], capture_output=True, text=True, timeout=120, check=False)


def test_shipped_config_loads_into_typed_objects() -> None:
    config = load_config()
    assert len(config.robot.links.length) == 11
    # Eq. 5's G_j are the link weights; links 0..9 are the 3.0 kg robot of Section 2.1 (docs/twin.md)
    assert sum(config.robot.links.mass[:10]) == pytest.approx(3.0, rel=1e-3)
    assert np.asarray(config.robot.links.mass[1:]) * 9.81 == pytest.approx([2.94] * 9 + [5.88], rel=1e-3)
    assert math.isclose(config.robot.wheels.diameter, 0.087)
    assert math.isclose(config.robot.imu.offset, math.radians(15))
    assert math.isclose(config.motors.torque_constant, 1.78)
    assert config.case("iii").backward_load == pytest.approx(2.9)
    assert config.case("iv").plate and config.case("v").extra_bump
    # 1.18 m overall: wheel radius + joint-to-joint lengths + wheel radius
    overall = config.robot.wheels.radius + sum(config.robot.links.length) + config.robot.active_wheel.diameter / 2
    assert overall == pytest.approx(1.18, abs=0.005)


def test_units_convert_to_si() -> None:
    wheels = load_dataclass(Wheels, {"diameter": "87 mm", "arm_travel": "0.3 cm"}, "x.yaml", "robot.wheels")
    assert wheels.diameter == pytest.approx(0.087)
    assert wheels.arm_travel == pytest.approx(0.003)


@pytest.mark.parametrize(
    ("data", "key", "fragment"),
    [
        ({"diameterr": 0.087}, "robot.wheels.diameterr", "did you mean 'diameter'"),
        ({"diameter": "87 kg"}, "robot.wheels.diameter", "units: m, cm, mm"),
        ({"diameter": -0.087}, "robot.wheels.diameter", "> 0"),
        ({"diameter": "big"}, "robot.wheels.diameter", "a number"),
        ({"friction": True}, "robot.wheels.friction", "a number"),
        ({"friction": float("nan")}, "robot.wheels.friction", "finite"),
    ],
)
def test_bad_values_name_the_key(data: dict[str, object], key: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_dataclass(Wheels, data, "robot.yaml", "robot.wheels")
    assert err.value.key == key
    assert err.value.file == "robot.yaml"
    assert fragment in str(err.value)


def test_wrong_list_length_is_reported(config_copy: Path) -> None:
    text = (config_copy / "robot.yaml").read_text().replace("0.2997, 0.5994]", "0.2997]")
    (config_copy / "robot.yaml").write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(config_copy)
    assert err.value.key == "robot.links.mass"
    assert "exactly 11 entries" in err.value.allowed


def test_section_in_two_files_is_an_error(config_copy: Path) -> None:
    (config_copy / "extra.yaml").write_text("sim:\n  timestep: 2 ms\n")
    with pytest.raises(ConfigError, match="second definition"):
        load_config(config_copy)


def test_overlay_replaces_only_its_keys(tmp_path: Path) -> None:
    overlay = tmp_path / "lab.yaml"
    overlay.write_text("motors:\n  port: /dev/ttyUSB3\n")
    config = load_config(overlays=[overlay])
    assert config.motors.port == "/dev/ttyUSB3"
    assert config.motors.baud == load_config().motors.baud


def test_cli_check_accepts_shipped_config() -> None:
    result = run_snake("config", "check")
    assert result.returncode == 0, result.stderr
    assert "ok" in result.stdout


def test_cli_check_single_files() -> None:
    result = run_snake("config", "check", *(str(p) for p in sorted(CONFIG_DIR.glob("*.yaml"))))
    assert result.returncode == 0, result.stderr
    assert result.stdout.count(": ok") == len(list(CONFIG_DIR.glob("*.yaml")))


def test_cli_check_misspelt_key_exits_2(config_copy: Path) -> None:
    path = config_copy / "hardware.yaml"
    path.write_text(path.read_text().replace("torque_constant:", "torque_konstant:"))
    result = run_snake("config", "check", str(path))
    assert result.returncode == 2
    assert "motors.torque_konstant" in result.stderr
    assert "torque_constant" in result.stderr  # the suggestion
    assert str(path) in result.stderr


def test_cli_check_out_of_range_exits_2(config_copy: Path) -> None:
    path = config_copy / "robot.yaml"
    path.write_text(path.read_text().replace("friction: 0.14", "friction: 14"))
    result = run_snake("config", "check", "--config-dir", str(config_copy))
    assert result.returncode == 2
    assert "robot.wheels.friction" in result.stderr and "found 14" in result.stderr
    assert "<= 2" in result.stderr


def test_cli_check_broken_yaml_exits_2(config_copy: Path) -> None:
    path = config_copy / "sim.yaml"
    path.write_text("sim:\n  timestep: [1\n")
    result = run_snake("config", "check", str(path))
    assert result.returncode == 2
    assert "invalid YAML at line" in result.stderr


def test_cli_show_prints_si_values() -> None:
    result = run_snake("config", "show", "robot")
    assert result.returncode == 0, result.stderr
    assert "diameter: 0.087" in result.stdout
    assert "offset: 0.2617" in result.stdout  # 15 deg in rad


def test_every_subcommand_has_help() -> None:
    from importlib.metadata import entry_points

    commands = sorted(ep.name for ep in entry_points(group="snake.commands"))
    assert "config" in commands
    top = run_snake("--help")
    assert top.returncode == 0
    for command in commands:
        assert command in top.stdout
        result = run_snake(command, "--help")
        assert result.returncode == 0, (command, result.stderr)
        assert f"usage: snake {command}" in result.stdout


def test_a_bare_off_in_yaml_is_the_word_off(config_copy: Path) -> None:
    path = config_copy / "trial.yaml"
    path.write_text(path.read_text().replace("safe_state: hold", "safe_state: off"))
    assert load_config(config_copy).trial.safe_state == "off"
    path.write_text(path.read_text().replace("safe_state: off", "safe_state: maybe"))
    with pytest.raises(ConfigError, match="one of 'hold', 'off'"):
        load_config(config_copy)
