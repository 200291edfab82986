"""Entry points load, `snake controllers` lists them and a ninth from another package, config gains are checked."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from snake_controllers import registry
from snake_controllers.base import Controller, build_controller
from snake_core.config import load_config

EIGHT = ["P", "P+HC", "P+HC-tau", "P+BC(A)", "P+BC(B)", "P+BC(C)", "P+HC+AP(A)", "P+HC+AP(B)"]
BIN = Path(sys.executable).parent


def run(cmd: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False, env=env)


@pytest.mark.parametrize("name", EIGHT)
def test_each_entry_point_loads_a_controller_with_params_and_description(name: str) -> None:
    cls = registry.load(name)
    assert issubclass(cls, Controller)
    assert isinstance(cls.description, str) and cls.description.startswith(name.replace("-tau", "-τ"))
    assert dataclasses.is_dataclass(cls.Params) and cls.Params.__dataclass_params__.frozen
    ctrl = build_controller(name, load_config())
    assert ctrl.n == 9


def test_shipped_gains_are_the_papers_in_si() -> None:
    config = load_config()
    p = {name: registry.params_for(config, name) for name in EIGHT}
    assert p["P"].period == 8.0
    assert (p["P+HC"].gain, p["P+HC"].target_force, p["P+HC"].max_force_error) == (0.4, 0.25, 0.25)
    assert (p["P+HC-tau"].head_current, p["P+HC-tau"].kp) == (0.016, -0.53)
    assert [p[f"P+BC({v})"].delta_scp for v in "ABC"] == pytest.approx([1e-4, 3.5e-5, 3e-4])
    assert p["P+BC(A)"].step == pytest.approx(2e-4) and p["P+BC(A)"].cycle == 0.01
    assert p["P+BC(A)"].max_bend == pytest.approx(1.0471975511965976)
    ap = p["P+HC+AP(A)"]
    assert (ap.alpha, ap.n_a, ap.n_p) == (0.08, 0, 2)
    assert ap.weight == ()  # G_j comes from the robot's link masses (docs/twin.md)
    from snake_controllers.controllers.active_pushing import PAPER_WEIGHTS

    built = build_controller("P+HC+AP(A)", config)
    assert built.weight == pytest.approx(PAPER_WEIGHTS, rel=1e-3)  # type: ignore[attr-defined]
    assert (ap.sigma, p["P+HC+AP(B)"].sigma) == (0.013, 0.039)


def test_snake_controllers_lists_the_eight_with_descriptions() -> None:
    out = run([str(BIN / "snake"), "controllers"])
    assert out.returncode == 0, out.stderr
    lines = {line.split()[0]: line for line in out.stdout.splitlines() if line.strip()}
    assert set(EIGHT) <= set(lines)
    assert "snake-controllers" in lines["P+HC"] and "Eq. 3" in lines["P+HC"]


NINTH = '''
"""A ninth controller living in its own package."""
from dataclasses import dataclass
import numpy as np
from snake_core.config import spec
from snake_core.signals import MODE_POSITION
from snake_controllers.base import Controller, Goals


@dataclass(frozen=True)
class StraightParams:
    speed: float = spec(0.1, unit="rad/s", ge=0.0)


class Straighten(Controller):
    description = "Straighten: relax every joint toward zero (a ninth, third-party controller)"
    Params = StraightParams
    sensors = frozenset({"motors"})

    def on_reset(self, t0, theta):
        self.goal = theta[: self.n].copy()

    def compute(self, t, dt, obs):
        step = self.params.speed * dt
        self.goal = np.sign(self.goal) * np.maximum(np.abs(self.goal) - step, 0.0)
        return Goals(MODE_POSITION, self.goal.copy())
'''


def test_a_controller_in_another_installed_package_appears_without_touching_ours(tmp_path: Path) -> None:
    pkg = tmp_path / "ninth"
    (pkg / "ninth_controller").mkdir(parents=True)
    (pkg / "ninth_controller" / "__init__.py").write_text(textwrap.dedent(NINTH))
    (pkg / "pyproject.toml").write_text(
        textwrap.dedent(
            """
            [build-system]
            requires = ["setuptools"]
            build-backend = "setuptools.build_meta"

            [project]
            name = "ninth-controller"
            version = "0.0.1"

            [project.entry-points."snake_controllers.controllers"]
            "Straighten" = "ninth_controller:Straighten"
            """
        )
    )
    target = tmp_path / "site"
    pip_args = ["install", "--quiet", "--no-deps", "--no-build-isolation", "--target", str(target), str(pkg)]
    pip = run([sys.executable, "-m", "pip", *pip_args])
    assert pip.returncode == 0, pip.stderr
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")]))
    out = run([str(BIN / "snake"), "controllers"], env=env)
    assert out.returncode == 0, out.stderr
    line = next(line for line in out.stdout.splitlines() if line.startswith("Straighten"))
    assert "ninth-controller" in line or "ninth_controller" in line
    assert "third-party" in line
    assert all(any(line.startswith(n + " ") for line in out.stdout.splitlines()) for n in EIGHT)
    # and it runs through our API, with the base class holding joint 10 and the yaw joints
    script = (
        "import numpy as np\n"
        "from snake_core.config import load_config\n"
        "from snake_controllers.base import build_controller\n"
        "from snake_controllers.observation import Observation\n"
        "c = build_controller('Straighten', load_config())\n"
        "th = np.full(10, 0.5)\n"
        "c.reset(0.0, th)\n"
        "cmd = c.update(1.0, Observation.make(1.0, th))\n"
        "print(round(cmd.goal_of('pitch_1'), 6), round(cmd.goal_of('pitch_10'), 6), cmd.goal_of('yaw_3'))\n"
    )
    res = run([sys.executable, "-c", script], env=env)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["0.4", "0.5", "0.0"]


def test_config_check_names_an_out_of_range_gain(config_copy: Path) -> None:
    snake = str(BIN / "snake")
    ok = run([snake, "config", "check", "--config-dir", str(config_copy)])
    assert ok.returncode == 0, ok.stderr
    path = config_copy / "controllers.yaml"
    path.write_text(path.read_text().replace("gain: 0.4 rad/(s*N)       # k_1", "gain: -0.4 rad/(s*N)", 1))
    bad = run([snake, "config", "check", "--config-dir", str(config_copy)])
    assert bad.returncode == 2
    assert "controllers.params.P+HC.gain" in bad.stderr
    assert ">= 0" in bad.stderr


def test_config_check_rejects_a_wrong_unit_and_an_unknown_key(config_copy: Path) -> None:
    from snake_core.config import ConfigError

    path = config_copy / "controllers.yaml"
    text = path.read_text()
    path.write_text(text.replace("delta_scp: 0.3 mm", "delta_scp: 0.3 kg"))
    with pytest.raises(ConfigError) as err:
        registry.validate_params(load_config(config_copy), path)
    assert err.value.key == "controllers.params.P+BC(C).delta_scp"
    path.write_text(text.replace("sigma: 0.039 rad/s", "sigmaa: 0.039 rad/s"))
    with pytest.raises(ConfigError) as err:
        registry.validate_params(load_config(config_copy), path)
    assert err.value.key == "controllers.params.P+HC+AP(B).sigmaa"
    assert "did you mean 'sigma'" in str(err.value)
