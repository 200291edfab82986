"""A trial's time series on the 60 Hz tracking timeline as a table (CSV or Parquet) for MATLAB, R or pandas."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from snake_core.config.robot import N_LINKS, N_PITCH, N_WHEELS

if TYPE_CHECKING:
    from snake_analysis.timeline import Frames

FloatArray = NDArray[np.float64]

FORMATS = ("csv", "parquet")
# topic -> the Frames fields it fills, with (column stem, unit)
EXPORTABLE: dict[str, tuple[tuple[str, str, str, str, int], ...]] = {
    # (Frames attribute, column prefix, quantity, unit, first index)
    "/motor_states": (
        ("current", "pitch", "current", "A", 1),
        ("position", "pitch", "position", "rad", 1),
        ("voltage", "pitch", "voltage", "V", 1),
        ("hardware_error", "pitch", "hardware_error", "bits", 1),
    ),
    "/contact_forces": (("force", "wheel", "force", "N", 1),),
    "/link_pitches": (("pitch", "link", "pitch", "rad", 0),),
    "/wheel_tracking": (("wheel_x", "wheel", "x", "m", 1), ("wheel_z", "wheel", "z", "m", 1)),
}
WIDTH = {"pitch": N_PITCH, "wheel": N_WHEELS, "link": N_LINKS}
TIME_COLUMNS = (
    ("stamp_s", "s, header stamp on the recording node's clock (simulated time on the twin)"),
    ("trial_time_s", "s since the first exported frame (the controller's run, S2.3)"),
)


class ExportError(Exception):
    """The bag cannot be exported as asked: unknown topic or format, unreadable bag, unwritable output."""


@dataclass(frozen=True)
class Table:
    """Columns of equal length, each with its unit; the first two are the time columns."""

    names: list[str]
    units: list[str]
    columns: list[FloatArray]
    meta: dict[str, str]

    @property
    def rows(self) -> int:
        return int(self.columns[0].size) if self.columns else 0


def parse_topics(items: Sequence[str] | None) -> list[str]:
    """Topics from a list whose items may themselves be comma-separated; leading '/' optional; [] = every topic."""
    out: list[str] = []
    for item in items or ():
        for part in item.replace(",", " ").split():
            name = part if part.startswith("/") else f"/{part}"
            if name not in EXPORTABLE:
                raise ExportError(f"topic {part!r} cannot be exported; choose from {', '.join(EXPORTABLE)}")
            if name not in out:
                out.append(name)
    return out or list(EXPORTABLE)


def table(frames: Frames, topics: Sequence[str], meta: dict[str, str]) -> Table:
    """The frames' columns of ``topics`` (wide format, one row per 60 Hz frame)."""
    names = ["stamp_s", "trial_time_s"]
    units = ["s", "s"]
    cols: list[FloatArray] = [frames.t.astype(float), (frames.t - frames.t[0]).astype(float)]
    for topic in topics:
        for attr, prefix, quantity, unit, first in EXPORTABLE[topic]:
            values = np.asarray(getattr(frames, attr), dtype=float)
            for c in range(WIDTH[prefix]):
                names.append(f"{prefix}_{c + first}_{quantity}_{unit}")
                units.append(unit)
                cols.append(values[:, c])
    return Table(names, units, cols, meta)


def load(path: Path, topics: Sequence[str]) -> Table:
    """Read and align a trial or bag directory; ExportError naming the file on bad input."""
    # imported here: the command's parser needs only the names above, not the analysis stack
    from snake_analysis.bag import BagError, read_bag
    from snake_analysis.timeline import FRAME_RATE, TimelineError, align
    from snake_analysis.trial import TrialError, locate

    try:
        where = locate(path)
        bag = read_bag(where.bag)
        frames = align(bag)
    except (TrialError, BagError, TimelineError) as exc:
        raise ExportError(str(exc)) from exc
    absent = [t for t in topics if _absent(bag, t)]
    if absent and len(absent) == len(topics):
        raise ExportError(f"{where.bag}: none of {', '.join(topics)} holds any message")
    meta = {
        "source": str(where.bag),
        "frame_rate_hz": str(FRAME_RATE),
        "clock": TIME_COLUMNS[0][1],
        "topics": ",".join(topics),
        "absent_topics": ",".join(absent),
        "alignment": "linear interpolation onto the 60 Hz frames (docs/analysis.md, Timeline); hardware_error held",
    }
    return table(frames, topics, meta)


def _absent(bag: object, topic: str) -> bool:
    attr = {
        "/motor_states": "motors",
        "/contact_forces": "forces",
        "/link_pitches": "pitches",
        "/wheel_tracking": "tracking",
    }
    return getattr(bag, attr[topic]) is None


def write(tab: Table, out: Path, fmt: str) -> Path:
    """Write ``tab`` as CSV (header row of names with units in them) or Parquet (units in the schema metadata)."""
    if fmt not in FORMATS:
        raise ExportError(f"format {fmt!r} unknown; choose from {', '.join(FORMATS)}")
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "csv":
            with out.open("w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(tab.names)
                for r in range(tab.rows):
                    w.writerow(["" if not np.isfinite(c[r]) else repr(float(c[r])) for c in tab.columns])
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            fields = [
                pa.field(n, pa.float64(), metadata={"unit": u}) for n, u in zip(tab.names, tab.units, strict=True)
            ]
            schema = pa.schema(fields, metadata={"snake": json.dumps(tab.meta)})
            arrays = [pa.array(c, type=pa.float64(), from_pandas=True) for c in tab.columns]
            pq.write_table(pa.Table.from_arrays(arrays, schema=schema), out)
    except OSError as exc:
        raise ExportError(f"{out}: cannot write ({exc.strerror or exc})") from exc
    return out
