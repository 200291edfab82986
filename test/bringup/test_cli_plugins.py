"""The ``snake`` command's subcommands as entry points: a named one loads alone, a broken one is isolated."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import EntryPoint

import pytest

from snake_bringup import cli

HEAVY = ("snake_bringup.campaign", "snake_bringup.inprocess", "snake_analysis.report", "mujoco")


def test_a_named_subcommand_loads_only_its_own_module() -> None:
    # in a fresh interpreter, so what this test process imported before does not count
    probe = (
        "import sys; from snake_bringup.cli import build_parser; "
        "p = build_parser(['analyze', 'x']); "
        "print(sorted(p._subparsers._group_actions[0].choices)); "
        f"print([m for m in {HEAVY!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    choices, heavy = out.stdout.splitlines()
    assert choices == "['analyze']" and heavy == "[]", out.stdout


def test_every_subcommand_is_listed_without_a_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    shown = capsys.readouterr().out
    for ep in cli.plugins(cli.GROUP):
        assert ep.name in shown


def test_a_broken_subcommand_is_named_and_the_others_still_run(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    real = {ep.name: ep for ep in cli.plugins(cli.GROUP)}
    broken = EntryPoint(name="broken", value="snake_no_such_module.command", group=cli.GROUP)
    monkeypatch.setattr(cli, "plugins", lambda group: (broken, real["analyze"], real["config"]))
    assert cli.main(["broken"]) == 2
    err = capsys.readouterr().err
    assert err.count("subcommand 'broken' (snake_no_such_module.command) is unavailable") == 1, err
    assert "invalid choice: 'broken'" in err and "'analyze'" in err and "'config'" in err
    assert cli.main(["analyze", "--help"]) == 0
    assert "BAG_OR_DIR" in capsys.readouterr().out
