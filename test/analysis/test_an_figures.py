"""The report of a partial campaign: missing cells marked, n on every bar, PDF + SVG + 300 dpi PNG, pictures embedded."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest

from snake_analysis.report import analyze_folder, number, quantity
from snake_analysis.synth import demo_trial, write_trial
from snake_analysis.trialstats import format_p


@pytest.fixture(scope="module")
def partial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """P in cases i and ii (3 and 1 trials), P+HC in case i only (2): P+HC in case ii was never run."""
    root = tmp_path_factory.mktemp("partial")
    for controller, case, seeds in (("P", "i", (0, 1, 2)), ("P", "ii", (3,)), ("P+HC", "i", (4, 5))):
        for s in seeds:
            write_trial(root / "trials", demo_trial(controller, case, s, duration=2.0))
    return root


def png_dpi(path: Path) -> float:
    data = path.read_bytes()
    i = data.index(b"pHYs")
    ppu_x, _ppu_y, unit = struct.unpack(">IIB", data[i + 4 : i + 13])
    assert unit == 1  # pixels per metre
    return ppu_x * 0.0254


def test_an_fig_partial_campaign_marks_missing_cells_and_prints_n(partial: Path) -> None:
    out = partial / "out"
    report = analyze_folder(partial / "trials", out)
    assert set(report.figures) >= {"success", "energy", "torque_force", "slope_steepest"}
    for key, png in {**report.figures, **report.pictures}.items():
        for ext in ("pdf", "svg", "png"):
            f = png.with_suffix(f".{ext}")
            assert f.is_file() and f.stat().st_size > 1000, (key, ext)
        assert png.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
        assert png_dpi(png) == pytest.approx(300, abs=1)
    # the SVG keeps its text as text: read the bar chart's marks from it
    svg = (out / "bar_max_torque.svg").read_text()
    assert svg.count(">n/a<") == 1  # P+HC in case ii
    assert ">n=3<" in svg and ">n=2<" in svg and ">n=1<" in svg
    # energy counts successful trials only: a cell that ran without a success says n=0, not n/a
    energy = report.groups
    zero = [g for g in energy if not g.values["energy"]]
    svg_e = (out / "bar_energy.svg").read_text()
    assert svg_e.count(">n/a<") == 1 and svg_e.count(">n=0<") == len(zero)
    md = (out / "report.md").read_text()
    assert "Not run: P+HC in case ii" in md
    for png in report.pictures.values():
        assert f"({png.name})" in md
    assert len(report.pictures) == 3  # one per controller and case that ran
    assert re.search(r"\d+/\d+ = \d+ % \[\d+(\.\d+)?, \d+(\.\d+)?\]", md)  # success k/n with its CI
    assert "e+0" not in md.split("## Trials")[0]  # no exponent notation for everyday numbers


def test_an_fig_number_formatting() -> None:
    assert number(1672.34) == "1672" and quantity(1672.34, "J") == "1672 J"
    assert number(0.012345) == "0.0123" and number(12.345) == "12.3"
    assert number(float("nan")) == "—" and number(3e-7) == "3.00e-07"
    assert format_p(0.0) == "P < 1e-300"
