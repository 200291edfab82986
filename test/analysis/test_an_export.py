"""`snake bag export`: a bag's time series on the 60 Hz tracking timeline as CSV and Parquet."""

from __future__ import annotations

import contextlib
import csv
import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_analysis.bag import read_bag
from snake_analysis.synth import demo_trial, write_trial
from snake_analysis.timeline import align
from snake_bringup import cli

SNAKE = Path(sys.executable).parent / "snake"


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_trial(tmp_path_factory.mktemp("export"), demo_trial("P+BC(A)", "i", 0, duration=2.0))


def run(*argv: str) -> subprocess.CompletedProcess[str]:
    """`snake bag ARGV` in this process, through the real top-level parser (no interpreter start-up per call)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(["bag", *argv])
        except SystemExit as exc:  # argparse's own errors
            code = int(exc.code or 0)
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())


def test_an_export_csv_is_the_aligned_frames(trial: Path, tmp_path: Path) -> None:
    out = tmp_path / "t.csv"
    res = run("export", str(trial), "--topics", "/motor_states,contact_forces", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "stamp_s" in res.stdout and "clock" in res.stdout
    frames = align(read_bag(trial / "bag"))
    with out.open() as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    assert head[:2] == ["stamp_s", "trial_time_s"]
    assert "pitch_1_current_A" in head and "wheel_10_force_N" in head and not any("_x_m" in h for h in head)
    assert len(body) == frames.n
    col = head.index("pitch_3_current_A")
    got = np.array([float(r[col]) if r[col] else np.nan for r in body])
    np.testing.assert_allclose(got, frames.current[:, 2], rtol=0, atol=0, equal_nan=True)
    t = np.array([float(r[0]) for r in body])
    np.testing.assert_allclose(np.diff(t), 1 / 60, atol=1e-9)


def test_an_export_parquet_keeps_units_and_space_separated_topics(trial: Path, tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    out = tmp_path / "t.parquet"
    res = run(
        "export",
        str(trial / "bag"),
        "--topics",
        "wheel_tracking",
        "/link_pitches",
        "--format",
        "parquet",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    tab = pq.read_table(out)
    frames = align(read_bag(trial / "bag"))
    assert tab.num_rows == frames.n
    field = tab.schema.field("wheel_1_x_m")
    assert field.metadata == {b"unit": b"m"}
    np.testing.assert_allclose(tab.column("wheel_1_x_m").to_numpy(), frames.wheel_x[:, 0])
    assert "link_0_pitch_rad" in tab.column_names and b"snake" in tab.schema.metadata


def test_an_export_bad_input_is_one_clear_line(trial: Path, tmp_path: Path) -> None:
    res = run("export", str(trial), "--topics", "/imu")
    assert res.returncode == 1 and "cannot be exported; choose from /motor_states" in res.stderr
    assert "Traceback" not in res.stderr
    res = run("export", str(tmp_path / "nothing"))
    assert res.returncode == 1 and "no such file or directory" in res.stderr
    res = run("export", str(trial), "--format", "xlsx")
    assert res.returncode == 2 and "invalid choice" in res.stderr and "snake bag export" in res.stderr
    res = subprocess.run([str(SNAKE), "bag", "--help"], capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0 and "export" in res.stdout
