"""snake sweep: grid and random points, resumable folders, bad input, and the same results on Ray as on the local pool."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_bringup.campaign import plan, varied
from snake_bringup.cli import main as snake_main
from snake_bringup.sweep import SweepError, manifest, plan_sweep, points, write_manifest
from snake_core.config.overrides import parse_vary

REPO = Path(__file__).resolve().parents[2]
RAY = Path(sys.executable).with_name("ray")
GAIN = "controllers.params.P+HC.gain=0.2:0.6"
JITTER = "sim.placement.jitter=1 mm:3 mm"


def test_a_grid_is_every_combination_and_a_sample_is_reproducible() -> None:
    varies = [parse_vary(GAIN), parse_vary(JITTER)]
    grid = points(varies, grid=3)
    assert len(grid) == 9 and len({json.dumps(p.overrides, sort_keys=True) for p in grid}) == 9
    assert sorted({p.overrides["controllers.params.P+HC.gain"] for p in grid}) == pytest.approx([0.2, 0.4, 0.6])
    sample = points(varies, samples=5, sample_seed=7)
    assert [p.overrides for p in sample] == [p.overrides for p in points(varies, samples=5, sample_seed=7)]
    assert [p.overrides for p in sample] != [p.overrides for p in points(varies, samples=5, sample_seed=8)]
    assert all(0.2 <= p.overrides["controllers.params.P+HC.gain"] <= 0.6 for p in sample)
    for bad in ({"grid": 2, "samples": 2}, {}):
        with pytest.raises(SweepError):
            points(varies, **bad)
    with pytest.raises(SweepError):
        points([])


def test_each_point_runs_every_seed_in_its_own_folder(tmp_path: Path) -> None:
    pts = points([parse_vary(GAIN)], grid=2)
    trials = plan_sweep(pts, ["P", "P+HC"], ["i"], 3, tmp_path)
    assert len(trials) == 2 * 2 * 3
    assert {t.spec.trial_dir.parent.name for t in trials} == {"p000", "p001"}
    assert len({t.spec.trial_dir for t in trials}) == len(trials)
    assert {t.spec.seed for t in trials} == {0, 1, 2}


def test_campaign_vary_draws_per_seed_alike_for_every_controller_and_case(tmp_path: Path) -> None:
    trials = varied(plan(["P", "P+HC"], ["i", "ii"], 3, tmp_path), [parse_vary(JITTER)])
    by_seed: dict[int, set[str]] = {}
    for t in trials:
        by_seed.setdefault(t.spec.seed, set()).add(t.overrides["sim.placement.jitter"])
    assert all(len(v) == 1 for v in by_seed.values())  # paired: every controller and case of a seed alike
    assert len({next(iter(v)) for v in by_seed.values()}) == 3  # and seeds differ


def test_a_folder_holding_another_sweep_is_refused(tmp_path: Path) -> None:
    varies = [parse_vary(GAIN)]
    doc = manifest(varies, points(varies, grid=2), ["P+HC"], ["i"], 1, 0, 0.0, {"grid": 2})
    write_manifest(tmp_path, doc)
    write_manifest(tmp_path, doc)  # the same sweep again: it resumes
    other = manifest(varies, points(varies, grid=3), ["P+HC"], ["i"], 1, 0, 0.0, {"grid": 3})
    with pytest.raises(SweepError, match="different sweep"):
        write_manifest(tmp_path, other)


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--vary", "controllers.params.P+HC.gian=0.1:0.2", "--grid", "2"], "gain"),
        (["--vary", "sim.placement.jitter=9 m:10 m", "--grid", "2"], "sim.placement.jitter"),
        (["--vary", "sim.placement.jitter=3:1", "--grid", "2"], "below"),
        (["--vary", GAIN], "either --grid"),
        (["--vary", GAIN, "--grid", "2", "--ray-address", "nowhere"], "ray-address"),
        (["--vary", GAIN, "--grid", "2", "--controllers", "Q"], "not registered"),
    ],
)
def test_bad_sweep_input_is_a_clear_message_and_exit_2(
    argv: list[str], says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert snake_main(["sweep", *argv, "--out", str(tmp_path / "s"), "--no-analysis"]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def ray_head() -> Iterator[str]:
    """A local Ray head with two worker slots, small memory, no dashboard; always stopped (its process group)."""
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    log = Path(temp) / "head.log"
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    with log.open("wb") as out:
        head = subprocess.Popen(
            [
                str(RAY),
                "start",
                "--head",
                "--block",
                f"--port={port}",
                "--node-ip-address=127.0.0.1",
                "--num-cpus=2",
                "--num-gpus=0",
                "--include-dashboard=false",
                "--object-store-memory=100000000",
                "--disable-usage-stats",
                f"--temp-dir={temp}",
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
    try:
        deadline = time.monotonic() + 180
        while b"block forever" not in log.read_bytes():
            if head.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the Ray head did not start:\n{log.read_text(errors='replace')[-3000:]}")
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            head.wait(30)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(head.pid, signal.SIGKILL)  # whatever of the head's group outlived the graceful stop
        head.wait(30)


def _sweep(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    args = [str(Path(sys.executable).with_name("snake")), "sweep", "--controllers", "P+HC", "--cases", "i"]
    args += ["--trials", "2", "--vary", GAIN, "--grid", "2", "--max-duration", "3", "--out", str(out), *extra]
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    return subprocess.run(args, capture_output=True, text=True, timeout=600, check=False, env=env)


def _results(out: Path) -> dict[str, dict[str, object]]:
    found = {}
    for path in sorted(out.glob("p*/*/result.json")):
        r = json.loads(path.read_text())
        for volatile in ("wall_time", "started_at"):
            r.pop(volatile)
        found[f"{path.parent.parent.name}/{path.parent.name}"] = r
    return found


@pytest.mark.timeout(900)
def test_a_sweep_on_ray_gives_the_local_pools_results(ray_head: str, tmp_path: Path) -> None:
    local = _sweep(tmp_path / "local", "--jobs", "2")
    assert local.returncode == 0, local.stdout[-2000:] + local.stderr[-2000:]
    remote = _sweep(tmp_path / "ray", "--ray-address", ray_head)
    assert remote.returncode == 0, remote.stdout[-2000:] + remote.stderr[-2000:]
    assert f"on Ray at {ray_head}" in remote.stdout
    a, b = _results(tmp_path / "local"), _results(tmp_path / "ray")
    assert len(a) == 4 and a == b
    # the two gains are two configs: their digests differ, and the analysis sees both values
    assert len({r["config_digest"] for r in a.values()}) == 2
    summary = (tmp_path / "ray" / "analysis" / "summary.csv").read_text()
    assert "0.2," in summary and "0.6," in summary
    assert (tmp_path / "ray" / "analysis" / "sweep_0_success.png").stat().st_size > 1000
    again = _sweep(tmp_path / "ray", "--ray-address", ray_head, "--no-analysis")  # resumes: nothing reruns
    assert again.returncode == 0 and again.stdout.count("resumed") + again.stderr.count("resumed") == 4
    assert _results(tmp_path / "ray") == b
