"""Generated hostile configs and argument lists, shared by test_fuzz_config_cli.py and bench/bench_fuzz.py.

Each ``check_*`` runs one generated case through the real loader or the real ``snake`` main(argv) and
fails (AssertionError) on a traceback-worthy exception, a run past ``LIMIT_S`` or a message over
``LIMIT_MESSAGE`` bytes; ``STATS`` keeps the worst time and message seen, for the bench.
"""

from __future__ import annotations

import contextlib
import copy
import io
import time
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from snake_core.config import _SECTION_TYPES as SECTION_TYPES
from snake_core.config import ConfigError, config_dir, load_dataclass, read_yaml

LIMIT_S = 2.0  # CPU seconds of this process: what a case costs, whatever else the machine runs
LIMIT_WALL_S = 20.0  # wall seconds: a case that blocks (waits on a port, a lock) fails here
LIMIT_MESSAGE = 2048


@dataclass
class Stats:
    """The worst of what the cases produced."""

    cases: dict[str, int] = field(default_factory=dict)
    refused: int = 0
    max_seconds: float = 0.0
    max_wall: float = 0.0
    max_message: int = 0
    worst: str = ""

    def note(self, kind: str, seconds: float, wall: float, message: str, refused: bool) -> None:
        self.cases[kind] = self.cases.get(kind, 0) + 1
        self.refused += int(refused)
        if seconds > self.max_seconds:
            self.max_seconds, self.worst = seconds, f"{kind}: {message[:200]}"
        self.max_wall = max(self.max_wall, wall)
        self.max_message = max(self.max_message, len(message.encode("utf-8", "replace")))


STATS = Stats()


class Clock:
    """CPU and wall time of one case."""

    def __init__(self) -> None:
        self.cpu, self.wall = time.process_time(), time.perf_counter()

    def read(self) -> tuple[float, float]:
        return time.process_time() - self.cpu, time.perf_counter() - self.wall


def _judge(kind: str, clock: Clock, message: str, refused: bool, what: object) -> None:
    seconds, wall = clock.read()
    STATS.note(kind, seconds, wall, message, refused)
    assert seconds < LIMIT_S, f"{kind} took {seconds:.2f} s of CPU: {str(what)[:300]}"
    assert wall < LIMIT_WALL_S, f"{kind} took {wall:.1f} s: {str(what)[:300]}"
    assert len(message.encode("utf-8", "replace")) <= LIMIT_MESSAGE, f"{kind}: a {len(message)}-char message"
    assert "Traceback" not in message, message[-2000:]


# -- values ---------------------------------------------------------------------------------------

WORDS = [
    "5",
    "5 mm",
    "5 furlongs",
    "5mm",
    " 5  mm ",
    "5 m m",
    "1e999 m",
    "nan",
    "NaN mm",
    "-inf s",
    "inf",
    "0x1p3",
    "1" * 400,
    "1" * 5000 + " m",
    "\x00",
    "\u221e",
    "5 deg",
    "100 ms",
    "0 ms",
    "-0",
    "hold",
    "off",
    "on",
    "P+HC",
    "",
    " ",
    "x" * 20000,
]
SCALARS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=10**300, max_value=10**420),
    st.sampled_from([0, 1, -1, 2**53 + 1, -(10**400), 10**400, 2**64]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.none(),
    st.text(max_size=30),
    st.sampled_from(WORDS),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=12) | st.dictionaries(st.text(max_size=12) | st.integers(), inner, max_size=6)
    ),
    max_leaves=40,
)


def bomb(levels: int = 9) -> list[Any]:
    """In memory, what a YAML alias bomb builds: 9**levels leaves sharing nine lists."""
    node: list[Any] = ["lol"] * 9
    for _ in range(levels - 1):
        node = [node] * 9
    return node


@cache
def plugin_params() -> dict[str, type]:
    """Each registered controller's Params class (read once: the entry-point scan is slow)."""
    from snake_controllers.registry import load, names

    return {name: load(name).Params for name in names()}


@cache
def shipped_sections() -> dict[str, tuple[Path, Any]]:
    out: dict[str, tuple[Path, Any]] = {}
    for path in sorted(config_dir().glob("*.yaml")):
        for name, data in read_yaml(path).items():
            out[name] = (path, data)
    return out


def _mutate(data: Any, draw: st.DrawFn) -> Any:
    """data with one place (chosen by draw) replaced, removed, renamed or wrapped."""
    root = {"_": copy.deepcopy(data)}
    parent: Any = root
    key: Any = "_"
    while True:
        node = parent[key]
        if isinstance(node, dict) and node and draw(st.booleans()):
            parent, key = node, draw(st.sampled_from(sorted(node, key=str)))
        elif isinstance(node, list) and node and draw(st.booleans()):
            parent, key = node, draw(st.integers(0, len(node) - 1))
        else:
            break
    action = draw(st.sampled_from(["replace", "replace", "replace", "bomb", "delete", "unknown", "wrap"]))
    if action == "replace":
        parent[key] = draw(VALUES)
    elif action == "bomb":
        parent[key] = bomb(draw(st.integers(2, 9)))
    elif action == "delete" and isinstance(parent, dict) and key != "_":
        del parent[key]
    elif action == "unknown" and isinstance(parent[key], dict):
        parent[key][draw(st.text(max_size=40) | st.sampled_from(["x" * 5000, "rate ", "stuck_distanse"]))] = 1
    else:
        parent[key] = [parent[key]]
    return root["_"]


def check_value(draw: st.DrawFn) -> None:
    """One shipped section with one place made hostile, validated in memory."""
    sections = shipped_sections()
    name = draw(st.sampled_from(sorted(sections)))
    path, data = sections[name]
    hostile = _mutate(data, draw)
    clock = Clock()
    message = ""
    try:
        section = load_dataclass(SECTION_TYPES[name], hostile, path, name)
        if name == "controllers":
            for controller, params in section.params.items():
                if controller in plugin_params():
                    load_dataclass(plugin_params()[controller], params, path, f"controllers.params.{controller}")
    except ConfigError as exc:
        message = str(exc)
    _judge("value", clock, message, bool(message), hostile)


# -- YAML text ------------------------------------------------------------------------------------

TOKENS = [
    "5",
    "1e999",
    "0x" + "f" * 3000,
    "1" * 400,
    "1" * 5000,
    "&a [*a]",
    "*undefined",
    "!!python/object/apply:os.system ['true']",
    "!!binary AAAA",
    "!!set {a, b}",
    "{a: 1, a: 2}",
    "[" * 200,
    "{a: " * 60 + "1" + "}" * 60,
    "'unterminated",
    '"\\xzz"',
    "\t5",
    "2026-13-45",
    "~",
    "5 furlongs",
    "5",
    "[1, 2, 3]",
    "? [1, 2]\n  : 3",
    "<<: {rate: 5 Hz}",
    "|\n    text",
    "%YAML 1.1",
    "---",
    "...",
]


def _alias_bomb(levels: int) -> str:
    lines = ['  b0: &b0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"  b{i}: &b{i} [" + ",".join([f"*b{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines)


@cache
def shipped_texts() -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(config_dir().glob("*.yaml"))}


def yaml_case(draw: st.DrawFn) -> bytes:
    """A shipped file with one text-level change, or a file of generated junk."""
    texts = shipped_texts()
    base = texts[draw(st.sampled_from(sorted(texts)))]
    lines = base.decode().splitlines()
    kind = draw(
        st.sampled_from(["token", "token", "token", "duplicate", "bomb", "truncate", "bytes", "junk", "deep", "indent"])
    )
    valued = [i for i, line in enumerate(lines) if ":" in line and not line.lstrip().startswith("#")]
    at = draw(st.sampled_from(valued)) if valued else 0
    if kind == "token" and valued:
        head = lines[at].split(":", 1)[0]
        token = draw(st.sampled_from(TOKENS) | st.text(max_size=40).filter(lambda t: "\n" not in t))
        lines[at] = f"{head}: {token}"
    elif kind == "duplicate" and valued:
        lines.insert(at + 1, lines[at])
    elif kind == "bomb" and valued:
        lines.insert(at + 1, _alias_bomb(draw(st.integers(2, 10))))
    elif kind == "truncate":
        return base[: draw(st.integers(0, len(base)))]
    elif kind == "bytes":
        cut = draw(st.integers(0, len(base)))
        return base[:cut] + draw(st.binary(min_size=1, max_size=8)) + base[cut:]
    elif kind == "junk":
        return draw(st.binary(max_size=300) | st.text(max_size=300).map(lambda t: t.encode("utf-8", "surrogatepass")))
    elif kind == "deep":
        depth = draw(st.integers(30, 3000))
        lines.append("  deep: " + "[" * depth + "]" * depth)
    elif kind == "indent" and valued:
        lines[at] = " " * draw(st.integers(0, 9)) + lines[at].lstrip()
    return ("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")


def check_yaml(draw: st.DrawFn, scratch: Path) -> None:
    """One generated YAML file through check_file (and the controller check where it applies)."""
    from snake_core.config import check_file

    text = yaml_case(draw)
    path = scratch / "fuzz.yaml"
    path.write_bytes(text)
    clock = Clock()
    message = ""
    try:
        sections = check_file(path)
        if "controllers" in sections:
            from snake_controllers.registry import validate_controller_section

            validate_controller_section(path)
    except ConfigError as exc:
        message = str(exc)
    _judge("yaml", clock, message, bool(message), text[:300])


# -- argument lists -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Places:
    """Paths the argument lists point at: a file, a missing path, an empty folder, a non-bag, a bad config."""

    file: str
    missing: str
    empty: str
    notbag: str
    badconfig: str
    out: str  # a fresh folder name under scratch (never created by a refused command)


def places(scratch: Path) -> Places:
    """Make the paths, and import every subcommand once (seconds on a loaded machine, not a per-run cost)."""
    from snake_bringup.cli import build_parser

    build_parser()
    (scratch / "a_file").write_text("not a folder\n")
    (scratch / "empty").mkdir(exist_ok=True)
    notbag = scratch / "notbag"
    notbag.mkdir(exist_ok=True)
    (notbag / "x_0.mcap").write_bytes(b"not an mcap file")
    bad = scratch / "badconfig"
    bad.mkdir(exist_ok=True)
    (bad / "trial.yaml").write_text("trial:\n  stuck_distance: 5\n  stuck_distance: 6\n")
    return Places(
        str(scratch / "a_file"),
        str(scratch / "missing"),
        str(scratch / "empty"),
        str(notbag),
        str(bad),
        str(scratch / "out_never_made"),
    )


BAD_INT = ["-1", "0", "1e3", "abc", "", "9" * 5000, "nan", "0x10", "1.5", "-99999999999999999999"]
BAD_FLOAT = ["nan", "inf", "-inf", "-1", "1e309", "abc", "", "1" * 400, "86401"]
BAD_CHOICE = ["vi", "", "x" * 3000, "I", "i ", "\u2163"]


def _bad_path(p: Places) -> list[str]:
    return [p.file, p.file + "/sub", ""]


def argv_case(draw: st.DrawFn, p: Places) -> tuple[list[str], bool]:
    """(argv, heavy): heavy commands always carry one value their parser refuses, so they never run."""
    pick = draw(st.sampled_from(["trial", "campaign", "demo", "calibrate", "config", "bag", "analyze", "other"]))
    good_dir = [p.empty, p.out]
    if pick == "trial":
        options: list[tuple[str, list[str], list[str]]] = [
            ("--controller", ["P", "P+HC", "nope"], []),
            ("--case", ["i", "v"], BAD_CHOICE),
            ("--hardware", ["sim"], ["robot", ""]),
            ("--out", good_dir, _bad_path(p)),
            ("--seed", ["0", "7"], BAD_INT[:1] + BAD_INT[2:]),
            ("--config-dir", [str(config_dir())], [p.missing, p.file]),
            ("--start", ["settle"], BAD_CHOICE),
            ("--max-duration", ["1", "0"], BAD_FLOAT),
        ]
    elif pick == "campaign":
        options = [
            ("--controllers", ["P", "P,P+HC"], [",", ""]),
            ("--cases", ["i"], [",,"]),
            ("--trials", ["1", "2"], BAD_INT),
            ("--jobs", ["1"], [*BAD_INT, "5000"]),
            ("--out", good_dir, _bad_path(p)),
            ("--seed-base", ["0"], BAD_INT[:1] + BAD_INT[2:]),
            ("--max-duration", ["1"], BAD_FLOAT),
            ("--config-dir", [str(config_dir())], [p.missing, p.file]),
        ]
    elif pick == "demo":
        options = [("--out", good_dir, _bad_path(p)), ("--controller", ["P"], []), ("--case", ["i"], BAD_CHOICE)]
    elif pick == "calibrate":
        options = [
            ("--port", ["/dev/null"], []),
            ("--config-dir", [str(config_dir())], [p.missing, p.file]),
            ("--settle", ["1"], BAD_FLOAT),
            ("--window", ["0.5"], BAD_FLOAT),
            ("--answers", [p.file], [p.missing, ""]),
        ]
    else:
        options = []
    if options:
        chosen = draw(st.lists(st.sampled_from(range(len(options))), unique=True, max_size=len(options)))
        forced = draw(st.sampled_from([i for i, o in enumerate(options) if o[2]]))
        if forced not in chosen:
            chosen.append(forced)
        argv = [pick] if pick != "calibrate" else ["calibrate", "fsr"]
        for i in draw(st.permutations(chosen)):
            flag, good, bad = options[i]
            argv += [flag, draw(st.sampled_from(bad)) if i == forced else draw(st.sampled_from(good + bad))]
        if pick == "trial" and draw(st.booleans()):
            argv = [a for a in argv if a != "--controller"]  # a required option missing is refused too
        return argv, True
    if pick == "config":
        action = draw(st.sampled_from(["check", "show", "bogus"]))
        argv = ["config", action]
        if action == "check":
            argv += draw(
                st.lists(st.sampled_from([p.file, p.missing, p.empty, p.badconfig + "/trial.yaml"]), max_size=3)
            )
        elif action == "show":
            argv += draw(st.lists(st.sampled_from(["robot", "nope", "x" * 3000]), max_size=1))
        if draw(st.booleans()):
            argv += [
                "--config-dir",
                draw(st.sampled_from([p.badconfig, p.missing, p.file, p.empty, str(config_dir())])),
            ]
        return argv, False
    if pick == "bag":
        sub = draw(st.sampled_from(["info", "repair", "export", "nope"]))
        paths = [p.file, p.missing, p.empty, p.notbag] + ([""] if sub != "export" else [])
        argv = ["bag", sub, draw(st.sampled_from(paths))]
        if sub == "info" and draw(st.booleans()):
            argv.append("--check")
        if sub == "repair" and draw(st.booleans()):
            argv += ["--out", draw(st.sampled_from(_bad_path(p)))]
        return argv, False
    if pick == "analyze":
        argv = ["analyze", draw(st.sampled_from([p.missing, p.empty, p.file, p.notbag]))]
        if draw(st.booleans()):
            argv += ["--out", draw(st.sampled_from(_bad_path(p)))]
        return argv, False
    junk = draw(
        st.lists(st.text(max_size=20) | st.sampled_from(["--help", "-h", "--bogus", "controllers", "-"]), max_size=6)
    )
    return ["controllers", *junk] if draw(st.booleans()) else junk, False


HEAVY = {"trial", "campaign", "demo", "calibrate", "bench", "sweep"}


def check_argv(draw: st.DrawFn, p: Places) -> None:
    """One generated argument list through the real `snake` main(argv), in this process."""
    from snake_bringup.cli import INTERNAL_ERROR, main

    argv, heavy = argv_case(draw, p)
    if not heavy and argv and argv[0] in HEAVY:
        argv = ["--bogus", *argv]  # random junk must never start a real trial
    out, err = io.StringIO(), io.StringIO()
    clock = Clock()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    message = err.getvalue()
    _judge("argv", clock, message, code != 0, argv)
    assert code != INTERNAL_ERROR, f"{argv!r}: {message}"
    if heavy:
        assert code == 2 and message.strip(), f"{[a[:40] for a in argv]}: exit {code}, {message[-500:]!r}"
    assert not Path(p.out).exists()
