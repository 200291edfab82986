"""``snake campaign``: the whole 8 controllers x 5 cases sweep on the twin, its report, and resuming."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from snake_bringup.campaign import CampaignError, finished, plan
from snake_core.config import CASE_NAMES

pytestmark = pytest.mark.slow

SNAKE = str(Path(sys.executable).with_name("snake"))
EIGHT = ["P", "P+HC", "P+HC-tau", "P+BC(A)", "P+BC(B)", "P+BC(C)", "P+HC+AP(A)", "P+HC+AP(B)"]
FIGURES = [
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
]


def snake(*args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run([SNAKE, *args], capture_output=True, text=True, timeout=timeout, check=False)


def test_every_controller_on_every_case_with_its_report(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    run = snake("campaign", "--trials", "1", "--jobs", "2", "--out", str(out))
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    results = [json.loads(p.read_text()) for p in sorted(out.glob("*/result.json"))]
    assert {(r["controller"], r["case"]) for r in results} == {(c, k) for c in EIGHT for k in CASE_NAMES}
    assert all(r["outcome"] in ("success", "failure") for r in results), [r["reason"] for r in results]
    table = (out / "success.md").read_text()
    for controller in EIGHT:
        assert f"| {controller} |" in table
    analysis = out / "analysis"
    for name in FIGURES:
        assert (analysis / name).stat().st_size > 1000, name
    report = (analysis / "report.md").read_text()
    for name in FIGURES:
        assert name in report, f"report does not show {name}"
    assert "40 trials analysed" in run.stdout


def test_a_campaign_resumes_where_it_stopped(tmp_path: Path) -> None:
    out = tmp_path / "c"
    first = snake(
        "campaign",
        "--controllers",
        "P",
        "--cases",
        "i",
        "--trials",
        "2",
        "--out",
        str(out),
        "--max-duration",
        "2",
        "--no-analysis",
    )
    assert first.returncode == 0, first.stderr
    # a trial that was cut short (no result) and one that finished
    (out / "p_i_s0001" / "result.json").unlink()
    before = (out / "p_i_s0000" / "result.json").stat().st_mtime_ns
    second = snake(
        "campaign",
        "--controllers",
        "P",
        "--cases",
        "i",
        "--trials",
        "2",
        "--out",
        str(out),
        "--max-duration",
        "2",
        "--no-analysis",
    )
    assert second.returncode == 0, second.stderr
    assert "P_i_s0000 resumed" in second.stderr
    assert "P_i_s0001 failure" in second.stderr
    assert (out / "p_i_s0000" / "result.json").stat().st_mtime_ns == before
    assert finished(plan(["P"], ["i"], 2, out)[1]) is not None


def test_bad_requests_are_refused() -> None:
    with pytest.raises(CampaignError, match="at least 1"):
        plan(["P"], ["i"], 0, Path("x"))
    run = snake("campaign", "--controllers", "P,NoSuch", "--trials", "1", "--out", "/tmp/never")
    assert run.returncode == 2 and "NoSuch" in run.stderr
    run = snake("campaign", "--cases", "vi", "--trials", "1", "--out", "/tmp/never")
    assert run.returncode == 2 and "vi" in run.stderr
