"""`snake analyze` on folders of synthetic trials: every figure, CSV and the report; bad input skipped."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_analysis.commands import analyze
from snake_analysis.report import analyze_folder
from snake_analysis.synth import demo_trial, write_trial

SNAKE = Path(sys.executable).parent / "snake"
FIGURES = (
    "bar_success.png",
    "bar_clearance.png",
    "bar_max_torque.png",
    "bar_max_total_current.png",
    "bar_propulsion.png",
    "bar_energy.png",
    "hist_suspended_no_contact.png",
    "hist_suspended_negative_torque.png",
    "hist_torque_force.png",
    "violin_slope_max_force.png",
    "violin_slope_steepest.png",
)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("campaign")
    for controller in ("P+HC", "P"):
        for case in ("ii", "i"):
            for seed in range(2):
                write_trial(root / "trials", demo_trial(controller, case, seed, duration=2.5))
    return root


def run(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(SNAKE), *argv], capture_output=True, text=True, timeout=120, check=False)


def test_an_cli_help() -> None:
    out = run(["analyze", "--help"])
    assert out.returncode == 0 and "BAG_OR_DIR" in out.stdout and "--out" in out.stdout


def test_an_cli_folder_writes_every_figure_and_the_report(campaign: Path) -> None:
    out_dir = campaign / "out"
    res = run(["analyze", str(campaign / "trials"), "--out", str(out_dir), "--formats", "png", "--no-pictures"])
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    for name in FIGURES:
        png = out_dir / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    md = (out_dir / "report.md").read_text()
    html = (out_dir / "report.html").read_text()
    for name in FIGURES:
        assert f"({name})" in md and f"src='{name}'" in html
    assert "Statistics of S3.3" in md
    with (out_dir / "trials.csv").open() as fh:
        trials = list(csv.DictReader(fh))
    assert len(trials) == 8
    with (out_dir / "summary.csv").open() as fh:
        groups = list(csv.DictReader(fh))
    # the paper's order: controllers P before P+HC, cases i before ii
    assert [(g["controller"], g["case"]) for g in groups] == [("P", "i"), ("P", "ii"), ("P+HC", "i"), ("P+HC", "ii")]
    for g in groups:
        members = [t for t in trials if t["controller"] == g["controller"] and t["case"] == g["case"]]
        torque = np.array([float(t["max_torque"]) for t in members])
        assert float(g["max_torque_mean"]) == pytest.approx(torque.mean())
        assert float(g["max_torque_sd"]) == pytest.approx(torque.std(ddof=1))
        success = [float(t["success"]) for t in members]
        assert float(g["success_mean"]) == pytest.approx(np.mean(success))
        energy = [float(t["energy"]) for t in members if t["outcome"] == "success"]
        if energy:
            assert float(g["energy_mean"]) == pytest.approx(np.mean(energy))
    with (out_dir / "statistics.csv").open() as fh:
        stats = {(r["test"], r["method"].split(",")[0].split(" (")[0]): r for r in csv.DictReader(fh)}
    assert len({t for t, _ in stats}) == 5
    torque = "max_torque_vs_nearest_wheel_force"
    # the paper's frame-pooled form counts frames; the trial-level fits count the 8 trials
    assert int(stats[(torque, "frame-pooled OLS")]["dof"]) > 100
    assert int(stats[(torque, "OLS")]["dof"]) == 7 and int(stats[(torque, "OLS")]["trials"]) == 8
    assert int(stats[(torque, "mixed model")]["trials"]) == 8
    assert float(stats[(torque, "mixed model")]["p"]) > float(stats[(torque, "frame-pooled OLS")]["p"])


def test_an_cli_bad_input_is_skipped_with_the_file_named(campaign: Path, tmp_path: Path) -> None:
    root = tmp_path / "mixed"
    shutil.copytree(campaign / "trials" / "P_i_s0000", root / "good")
    shutil.copytree(campaign / "trials" / "P_i_s0001", root / "truncated")
    mcap = next((root / "truncated" / "bag").glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:3000])
    shutil.copytree(campaign / "trials" / "P+HC_i_s0000", root / "orphan")
    (root / "orphan" / "result.json").unlink()
    shutil.copytree(campaign / "trials" / "P+HC_i_s0001", root / "garbled")
    (root / "garbled" / "result.json").write_text("{not json")
    res = run(["analyze", str(root), "--out", str(tmp_path / "out"), "--formats", "png", "--no-pictures"])
    assert res.returncode == 0
    assert "Traceback" not in res.stderr
    assert str(root / "truncated" / "bag") in res.stderr
    assert str(root / "orphan" / "result.json") in res.stderr
    assert str(root / "garbled" / "result.json") in res.stderr
    assert "analysed 1 trial" in res.stdout
    md = (tmp_path / "out" / "report.md").read_text()
    assert "Skipped" in md and "truncated" in md


def test_an_cli_bad_format_is_the_subcommands_error() -> None:
    res = run(["analyze", ".", "--formats", "png,jpeg"])
    assert res.returncode == 2 and "snake analyze: error: argument --formats" in res.stderr and "jpeg" in res.stderr


def test_an_cli_nothing_to_analyse_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    parser = __import__("argparse").ArgumentParser()
    analyze.add_arguments(parser)
    assert analyze.main(parser.parse_args([str(tmp_path / "empty")])) == 1
    assert "no trial could be analysed" in capsys.readouterr().err


def test_an_cli_missing_path_is_refused_before_the_analysis_loads(tmp_path: Path) -> None:
    res = run(["analyze", str(tmp_path / "missing")])
    assert res.returncode == 2, res.stderr
    assert "snake analyze: error: argument BAG_OR_DIR" in res.stderr and "does not exist" in res.stderr


def test_an_cli_single_trial_api(campaign: Path, tmp_path: Path) -> None:
    report = analyze_folder(campaign / "trials" / "P_ii_s0001", tmp_path / "one", pictures=False, formats=("png",))
    assert len(report.trials) == 1 and report.trials[0].controller == "P"
    assert report.html is not None and report.html.is_file()
    assert set(report.figures) >= {"success", "energy", "torque_force", "slope_steepest"}
