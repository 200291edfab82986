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


def snake(*args: str, timeout: float = 1400) -> subprocess.CompletedProcess[str]:
    return subprocess.run([SNAKE, *args], capture_output=True, text=True, timeout=timeout, check=False)


# 40 twin trials of 8 s and their analysis; the full-length study (8 x 5 x 5) is bench/bench_campaign.py.
@pytest.mark.timeout(900)
def test_every_controller_on_every_case_with_its_report(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    run = snake("campaign", "--trials", "1", "--jobs", "2", "--max-duration", "8", "--out", str(out))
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


def _children(pid: int) -> set[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True, check=False)
    return {int(p) for p in out.stdout.split()}


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text(errors="replace")
    except OSError:
        return ""  # a short-lived child (git, for the provenance) ended between ps and this read


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_killed_campaign_takes_its_workers_with_it(tmp_path: Path) -> None:
    import os
    import signal
    import time

    proc = subprocess.Popen(
        [
            SNAKE,
            "campaign",
            "--controllers",
            "P",
            "--cases",
            "i",
            "--trials",
            "4",
            "--jobs",
            "2",
            "--out",
            str(tmp_path / "c"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        workers: set[int] = set()
        # the pool's workers (its resource tracker is a child too, and ends by itself)
        while time.monotonic() < deadline and len(workers) < 2:
            workers = (
                {p for p in _children(proc.pid) if "multiprocessing-fork" in _cmdline(p)}
                if proc.poll() is None
                else set()
            )
            time.sleep(0.2)
        assert len(workers) >= 2, "the campaign started no pool workers"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.2)
        left = [p for p in workers if _alive(p)]
        for p in left:
            os.kill(p, signal.SIGKILL)
        assert not left, f"workers {left} outlived their killed campaign"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
