"""Reading a trial's rosbag2 bag with rosbags into numpy arrays, one record per topic."""

from __future__ import annotations

import gc
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from snake_core.config.robot import N_LINKS, N_PITCH, N_WHEELS

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


SNAKE_TYPES = (
    "ContactForces",
    "ControllerStatus",
    "LinkPitches",
    "MotorCommand",
    "MotorStates",
    "TerrainProfile",
    "TrialStatus",
    "WheelTracking",
)

# Topics the analysis reads; the 100 Hz command and status streams are not needed for any metric
# and are skipped, which keeps a 100 s trial well inside the bench goal.
TOPICS = ("/motor_states", "/contact_forces", "/link_pitches", "/wheel_tracking", "/terrain", "/trial_status")


class BagError(Exception):
    """A bag directory is missing, truncated or holds messages the analysis cannot read."""

    def __init__(self, path: Path, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True)
class MotorSeries:
    """/motor_states for pitch_1..pitch_10 (column j-1 is joint j); NaN where a servo was absent or invalid."""

    t: FloatArray
    position: FloatArray  # rad
    current: FloatArray  # A
    voltage: FloatArray  # V, NaN when not read that cycle
    hardware_error: IntArray  # Hardware Error Status bits (addr 70)


@dataclass(frozen=True)
class ForceSeries:
    """/contact_forces: wheel k's FSR sum in column k-1."""

    t: FloatArray
    force: FloatArray  # N


@dataclass(frozen=True)
class PitchSeries:
    """/link_pitches: link i's pitch in column i."""

    t: FloatArray
    pitch: FloatArray  # rad


@dataclass(frozen=True)
class TrackingSeries:
    """/wheel_tracking: wheel k's centre in column k-1 (NaN where a wheel was not tracked)."""

    t: FloatArray
    x: FloatArray  # m
    z: FloatArray  # m


@dataclass(frozen=True)
class TerrainLine:
    """/terrain: the profile polyline of the case."""

    case_name: str
    x: FloatArray
    z: FloatArray
    finish_x: float


@dataclass(frozen=True)
class StatusSeries:
    """/trial_status: phase, stall count and identity of the trial."""

    t: FloatArray
    phase: IntArray
    stalls: IntArray
    trial_id: str
    controller: str
    case_name: str


@dataclass
class BagData:
    """Everything the analysis reads from one bag; a topic absent from the bag is None and noted."""

    path: Path
    motors: MotorSeries | None = None
    forces: ForceSeries | None = None
    pitches: PitchSeries | None = None
    tracking: TrackingSeries | None = None
    terrain: TerrainLine | None = None
    status: StatusSeries | None = None
    notes: list[str] = field(default_factory=list)


def msg_dir() -> Path | None:
    """Where the snake_msgs .msg files are: the venv's share dir, else the source tree."""
    candidates = [Path(sys.prefix) / "share" / "snake_msgs" / "msg"]
    candidates += [p / "snake_msgs" / "msg" for p in Path(__file__).resolve().parents]
    for c in candidates:
        if (c / "MotorStates.msg").is_file():
            return c
    return None


def _shipped_snake_types() -> dict[str, Any]:
    from rosbags.typesys import get_types_from_msg

    directory = msg_dir()
    types: dict[str, Any] = {}
    if directory is None:
        return types
    for name in SNAKE_TYPES:
        text = (directory / f"{name}.msg").read_text(encoding="utf-8")
        types.update(get_types_from_msg(text, f"snake_msgs/msg/{name}"))
    return types


def snake_typestore(embedded: dict[str, Any] | None = None) -> Any:
    """A Jazzy typestore with snake_msgs: the bag's ``embedded`` definitions first, the .msg files for the rest."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    own = {k: v for k, v in (embedded or {}).items() if k not in store.fielddefs}
    shipped = {k: v for k, v in _shipped_snake_types().items() if k not in own}
    store.register({**shipped, **own})
    return store


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def _columns(names: Iterable[str], prefix: str, n: int) -> list[tuple[int, int]]:
    """(message index, column) pairs for names prefix1..prefixN."""
    pairs = []
    for i, name in enumerate(names):
        if name.startswith(prefix):
            suffix = name[len(prefix) :]
            if suffix.isdigit() and 1 <= int(suffix) <= n:
                pairs.append((i, int(suffix) - 1))
    return pairs


class _Collector:
    """Accumulates deserialised messages per topic, then stacks them into arrays."""

    def __init__(self) -> None:
        self.rows: dict[str, list[Any]] = {t: [] for t in TOPICS}
        self._col_cache: dict[tuple[str, tuple[str, ...]], tuple[NDArray[np.intp], NDArray[np.intp]]] = {}

    def cols(self, key: str, names: list[str], prefix: str, n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        names_t = tuple(names)
        cached = self._col_cache.get((key, names_t))
        if cached is None:
            pairs = _columns(names_t, prefix, n)
            src = np.array([p[0] for p in pairs], dtype=np.intp)
            dst = np.array([p[1] for p in pairs], dtype=np.intp)
            cached = (src, dst)
            self._col_cache[(key, names_t)] = cached
        return cached


def _fill(n: int, width: int) -> FloatArray:
    return np.full((n, width), np.nan)


Group = tuple[NDArray[np.intp], tuple[str, ...], tuple[NDArray[np.intp], NDArray[np.intp]]]


def _groups(msgs: list[Any], col: _Collector, key: str, prefix: str, n: int) -> list[Group]:
    """Row indexes of the messages sharing one name list, the list, and its (source, column) indexes.

    A trial's stream keeps one name list throughout, so each field is stacked once per group rather
    than indexed once per message.
    """
    first = msgs[0].name if msgs else []
    if all(m.name == first for m in msgs):  # one list compare per message, in C
        by_names = {tuple(first): list(range(len(msgs)))}
    else:
        by_names = {}
        for r, m in enumerate(msgs):
            by_names.setdefault(tuple(m.name), []).append(r)
    return [
        (np.asarray(rows, dtype=np.intp), names, col.cols(key, list(names), prefix, n))
        for names, rows in by_names.items()
    ]


def _stack(msgs: list[Any], rows: NDArray[np.intp], field: str, width: int, dtype: Any = float) -> NDArray[Any]:
    """One array field of the given rows, as rows x ``width`` (the name list's length).

    A message whose field is shorter than its name list (a driver that fills only some fields)
    reads NaN (0 for integer and boolean fields) where it has no value.
    """
    values = [getattr(msgs[r], field) for r in rows]
    try:
        out = np.array(values, dtype=dtype)  # equal lengths, the usual case: one conversion in C
    except ValueError:  # ragged
        out = np.empty(0)
    if out.shape == (len(values), width):
        return out
    fill = np.nan if np.dtype(dtype).kind == "f" else 0
    out = np.full((len(values), width), fill, dtype=dtype)
    for i, v in enumerate(values):
        flat = np.asarray(v, dtype=dtype).ravel()[:width]
        out[i, : flat.size] = flat
    return out


def _motors(t: FloatArray, msgs: list[Any], col: _Collector) -> MotorSeries:
    n = len(msgs)
    pos, cur, volt = _fill(n, N_PITCH), _fill(n, N_PITCH), _fill(n, N_PITCH)
    err = np.zeros((n, N_PITCH), dtype=np.int64)
    for rows, names, (src, dst) in _groups(msgs, col, "motors", "pitch_", N_PITCH):
        w = len(names)
        valid = _stack(msgs, rows, "valid", w, bool)[:, src]
        for out, name in ((pos, "position"), (cur, "current"), (volt, "voltage")):
            block = out[rows[:, None], dst[None, :]]
            np.copyto(block, _stack(msgs, rows, name, w)[:, src], where=valid)
            out[rows[:, None], dst[None, :]] = block
        err[rows[:, None], dst[None, :]] = _stack(msgs, rows, "hardware_error", w, np.int64)[:, src]
    return MotorSeries(t, pos, cur, volt, err)


def _rows(msgs: list[Any], field: str, width: int) -> FloatArray:
    """One array field per message, NaN-padded to ``width`` columns."""
    out = _fill(len(msgs), width)
    for r, m in enumerate(msgs):
        vals = np.asarray(getattr(m, field), dtype=float)[:width]
        out[r, : vals.size] = vals
    return out


def _forces(t: FloatArray, msgs: list[Any]) -> ForceSeries:
    return ForceSeries(t, _rows(msgs, "force", N_WHEELS))


def _pitches(t: FloatArray, msgs: list[Any]) -> PitchSeries:
    return PitchSeries(t, _rows(msgs, "pitch", N_LINKS))


def _tracking(t: FloatArray, msgs: list[Any], col: _Collector) -> TrackingSeries:
    n = len(msgs)
    x, z = _fill(n, N_WHEELS), _fill(n, N_WHEELS)
    for rows, names, (src, dst) in _groups(msgs, col, "tracking", "wheel_", N_WHEELS):
        x[rows[:, None], dst[None, :]] = _stack(msgs, rows, "x", len(names))[:, src]
        z[rows[:, None], dst[None, :]] = _stack(msgs, rows, "z", len(names))[:, src]
    return TrackingSeries(t, x, z)


def _status(t: FloatArray, msgs: list[Any]) -> StatusSeries:
    phase = np.array([int(m.phase) for m in msgs], dtype=np.int64)
    stalls = np.array([int(m.stalls) for m in msgs], dtype=np.int64)
    last = msgs[-1]
    return StatusSeries(t, phase, stalls, str(last.trial_id), str(last.controller), str(last.case_name))


def _sorted(stamps: list[float], msgs: list[Any]) -> tuple[FloatArray, list[Any]]:
    """The messages in stamp order, and their stamps (each taken once, while reading)."""
    # Stamps, not receive order, define the timeline; a late message must not fold time back.
    t = np.asarray(stamps, dtype=float)
    order = np.argsort(t, kind="stable")
    return t[order], [msgs[i] for i in order]


# Type stores by the bag's embedded definitions: the bags of one campaign (one recorder, one
# snake_msgs) share theirs, and building one costs more than reading a short trial's messages.
_STORES: dict[tuple[tuple[str, str, str], ...], Any] = {}
_STORES_KEPT = 16


def _typestore_for(connections: list[Any]) -> Any:
    """Types from the bag's embedded definitions, with the shipped ones where the bag has none or bad ones."""
    key = tuple(sorted({(c.msgtype, str(c.msgdef.format), c.msgdef.data or "") for c in connections}))
    store = _STORES.get(key)
    if store is None:
        if len(_STORES) >= _STORES_KEPT:
            _STORES.pop(next(iter(_STORES)))
        store = _STORES[key] = _build_typestore(connections)
    return store


def _build_typestore(connections: list[Any]) -> Any:
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    embedded: dict[str, Any] = {}
    for conn in connections:
        fmt, text = conn.msgdef.format, conn.msgdef.data
        if fmt == MessageDefinitionFormat.NONE or not text:
            continue
        try:
            parsed = (
                get_types_from_msg(text, conn.msgtype)
                if fmt == MessageDefinitionFormat.MSG
                else get_types_from_idl(text)
            )
        except Exception:  # a definition rosbags cannot parse: the shipped .msg files still describe it
            continue
        embedded.update(parsed)
    try:
        return snake_typestore(embedded)
    except Exception:  # embedded definitions that contradict each other: fall back to the shipped ones
        return snake_typestore()


def read_bag(path: Path) -> BagData:
    """Read the topics the analysis needs from the bag directory at ``path``."""
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.exists():
        raise BagError(path, "no such bag directory")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise BagError(path / "metadata.yaml", "missing: not a rosbag2 bag directory")
    data = BagData(path=path)
    col = _Collector()
    stamps: dict[str, list[float]] = {t: [] for t in TOPICS}
    msgs: dict[str, list[Any]] = {t: [] for t in TOPICS}
    # The cyclic collector would walk every message kept so far, again and again as they pile up
    # (a 100 s trial keeps ~10k): off while reading; any cycles left are collected once it is back on.
    collecting = gc.isenabled()
    gc.disable()
    try:
        # Reader, not AnyReader: a recorder's type hash that differs from rosbags' own must not stop the analysis.
        with Reader(path) as reader:
            conns = [c for c in reader.connections if c.topic in TOPICS]
            store = _typestore_for(conns)
            deserialize = store.deserialize_cdr
            # per connection: its type and the two lists it appends to (no lookups per message)
            sinks = {c.id: (c.msgtype, stamps[c.topic].append, msgs[c.topic].append) for c in conns}
            for conn, _ts, raw in reader.messages(connections=conns):
                msgtype, add_stamp, add_msg = sinks[conn.id]
                msg = deserialize(raw, msgtype)
                add_stamp(_stamp(msg))
                add_msg(msg)
    except Exception as exc:  # rosbags raises many types for a damaged file; all mean "unreadable bag"
        raise BagError(
            path,
            f"unreadable bag, truncated or damaged ({type(exc).__name__}: {str(exc)[:200]}); "
            f"`snake bag repair {path}` writes what is intact beside it",
        ) from exc
    finally:
        if collecting:
            gc.enable()
    times: dict[str, FloatArray] = {}
    for topic in TOPICS:
        times[topic], col.rows[topic] = _sorted(stamps[topic], msgs[topic])
        if not col.rows[topic]:
            data.notes.append(f"topic {topic} missing or empty in {path}")
    rows = col.rows
    if rows["/motor_states"]:
        data.motors = _motors(times["/motor_states"], rows["/motor_states"], col)
    if rows["/contact_forces"]:
        data.forces = _forces(times["/contact_forces"], rows["/contact_forces"])
    if rows["/link_pitches"]:
        data.pitches = _pitches(times["/link_pitches"], rows["/link_pitches"])
    if rows["/wheel_tracking"]:
        data.tracking = _tracking(times["/wheel_tracking"], rows["/wheel_tracking"], col)
    if rows["/terrain"]:
        m = rows["/terrain"][-1]
        data.terrain = TerrainLine(
            str(m.case_name), np.asarray(m.x, dtype=float), np.asarray(m.z, dtype=float), float(m.finish_x)
        )
    if rows["/trial_status"]:
        data.status = _status(times["/trial_status"], rows["/trial_status"])
    return data
