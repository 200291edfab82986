"""The fault matrix of issue 10: each fault, injected into a running trial, ends it named, on /diagnostics, safe.

Robot path: the real bus node and bridge against the pty emulators; twin path: the mock hardware node.
For every fault: result.json's end reason names it, /diagnostics carried it (where the node that
reports it is alive), and the servos are safe within SAFE_WITHIN s of the injection (on the twin, s of
the twin's clock, which a frozen controller slows to one period per lockstep timeout): torque off, or
position mode holding the present angle (or stopped by a tripped watchdog), the Bus Watchdog armed.
docs/safety.md gives the figures this test measures (`-s` prints them).
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from snake_core.config import load_config
from snake_hw.dynamixel import control_table as ct
from snake_hw.emulators.host import BoardSpec, ChainSpec, EmulatorHost

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent
STRANGER = Path(__file__).with_name("_stranger.py")
REPO_CONFIG = Path(__file__).resolve().parents[2] / "config"
CFG_IDS = tuple(load_config(REPO_CONFIG).motors.pitch_ids)  # the copies change paths and domain only
PITCH_NAMES = tuple(load_config(REPO_CONFIG).robot.pitch_names)
# An injection returns the moment its fault began when that is after the call (a process that must start
# first), else None: the fault began at the call.
Inject = Callable[["Trial"], float | None]
SAFE_WITHIN = 3.0  # s from the injection to a safe robot, generous for a loaded machine (measured: docs/safety.md)
HOLD_TICKS = 25  # |Goal Position - Present Position| of a held servo, ticks (0.088 deg each)
FIGURES: dict[str, dict[str, float]] = {}


class Watcher:
    """A test-side node: /diagnostics, /trial_status and /motor_states as they come, plus a publisher to misuse."""

    def __init__(self, context: Any) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from snake_msgs.msg import MotorStates, TrialStatus
        from snake_ros import topics

        self.node = rclpy.create_node("fault_matrix_watcher", context=context)
        self.lock = threading.Lock()
        self.diagnostics: list[tuple[float, Any]] = []
        self.status: Any = None
        self.states: Any = None
        self.modes: dict[str, set[int]] = {}  # every operating mode /motor_states showed, by joint
        q = topics.SUB_QOS
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._diag, q)
        self.node.create_subscription(TrialStatus, topics.TRIAL_STATUS, self._status, q)
        self.node.create_subscription(MotorStates, topics.MOTOR_STATES, self._states, q)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.running:
            with contextlib.suppress(Exception):
                self.executor.spin_once(timeout_sec=0.05)

    def _diag(self, msg: Any) -> None:
        with self.lock:
            self.diagnostics.append((time.monotonic(), msg))

    def _status(self, msg: Any) -> None:
        self.status = msg

    def _states(self, msg: Any) -> None:
        self.states = msg
        with self.lock:
            for name, mode in zip(msg.name, msg.operating_mode, strict=False):
                self.modes.setdefault(name, set()).add(int(mode))

    def faults(self, since: float) -> list[tuple[float, str, str]]:
        """(arrival, status name, fault code) of every WARN or ERROR status with a fault since ``since``."""
        out = []
        with self.lock:
            for t, arr in self.diagnostics:
                if t < since:
                    continue
                for s in arr.status:
                    level = int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level)
                    codes = [kv.value for kv in s.values if kv.key == "fault"]
                    if level >= 1 and codes:  # a foreign commander is WARN on the hardware side
                        out.append((t, s.name, codes[0]))
        return out

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=2.0)
        self.node.destroy_node()


@dataclass
class Trial:
    """One `snake trial` run with its devices; what the injection needs."""

    tmp: Path
    hardware: str
    config_dir: Path
    out: Path
    watcher: Watcher
    devices: EmulatorHost | None = None  # the emulated chain and board, in a process of their own
    process: subprocess.Popen[str] | None = None
    extra: list[subprocess.Popen[str]] = field(default_factory=list)
    cleanups: list[Callable[[], None]] = field(default_factory=list)

    def pid_of(self, executable: str) -> int:
        """The trial's node process (its command line names this trial's config directory)."""
        mine = str(self.config_dir).encode()
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit() or (self.process is not None and int(entry.name) == self.process.pid):
                continue
            with contextlib.suppress(OSError):
                argv = (entry / "cmdline").read_bytes().split(b"\0")
                if any(a.endswith(executable.encode()) for a in argv[:2]) and mine in b" ".join(argv):
                    return int(entry.name)
        raise AssertionError(f"no {executable} process of this trial")

    def spawn(self, executable: str, params: dict[str, str]) -> subprocess.Popen[str]:
        args = [str(BIN / executable), "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={v}"]
        p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.extra.append(p)
        return p


def _config(tmp: Path, chain: Path | None, board: Path | None) -> Path:
    config_dir = tmp / "config"
    shutil.copytree(REPO_CONFIG, config_dir)
    hardware = config_dir / "hardware.yaml"
    text = hardware.read_text().replace("domain_id: 57", f"domain_id: {os.environ['ROS_DOMAIN_ID']}")
    if chain is not None and board is not None:
        text = text.replace("/dev/ttyUSB0", str(chain)).replace("/dev/ttyACM0", str(board))
        # The emulated chain answers from a process of its own (EmulatorHost), but on a loaded machine
        # a process can still go unscheduled for a few hundred ms, which a servo on the robot's bus
        # never does. The silent-servo rows then take 1 s to be named, not 0.25 s, and the whole chain
        # is lost after 1 s of silence, not 0.5 s (a CI run starved it 0.5 s while a second bus node
        # started, when the chain was still a thread of the test process).
        # The same for the bridge's silent board (stale_after), whose row a loaded run here lost to a 0.9 s gap.
        text = (
            text.replace("silent_after: 250 ms", "silent_after: 1 s")
            .replace("lost_after: 500 ms", "lost_after: 1 s")
            .replace("stale_after: 500 ms", "stale_after: 1 s")
        )
    hardware.write_text(text)
    return config_dir


@pytest.fixture
def watcher(ros_context: Any) -> Iterator[Watcher]:
    w = Watcher(ros_context)
    try:
        yield w
    finally:
        w.close()


def _servos_safe(devices: EmulatorHost, ids: list[int]) -> str:
    """'' when every pitch servo is safe, else why not (the first that is not)."""
    for s in devices.servos(ids):
        sid = s.id
        watchdog = s.table[ct.BUS_WATCHDOG]
        if not s.torque:
            continue
        if watchdog == 0:
            return f"ID {sid}: torque on with the Bus Watchdog off"
        if watchdog == 0xFF:
            continue  # tripped: the servo has stopped itself where it is
        mode = s.table[ct.OPERATING_MODE]
        if mode != 3:
            return f"ID {sid}: torque on in mode {mode}"
        if abs(s.get(ct.GOAL_POSITION, 4, signed=True) - s.position) > HOLD_TICKS:
            return f"ID {sid}: goal {s.get(ct.GOAL_POSITION, 4, signed=True)} far from present {s.position:.0f}"
    return ""


def _extra_output(trial: Trial) -> list[str]:
    """The tail of what each injected process printed (those that have exited)."""
    return [p.communicate()[0][-1500:] for p in trial.extra if p.poll() is not None]


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def _twin_safe(states: Any) -> str:
    if states is None:
        return "no motor states"
    for name, mode, torque in zip(states.name, states.operating_mode, states.torque_enabled, strict=False):
        if name.startswith("pitch_") and torque and int(mode) != 3:
            return f"{name}: torque on in mode {int(mode)}"
    return ""


def run_fault(
    trial: Trial,
    inject: Inject,
    controller: str = "P",
    reason: tuple[str, ...] = (),
    diag: str | None = None,
    fault: tuple[str, ...] = (),
    max_duration: float = 20.0,
    untouched: str = "",
    met: str = "",
) -> dict[str, float]:
    """Start the trial, inject once RUNNING, wait for the end; assert reason, /diagnostics and the safe state."""
    args = [str(BIN / "snake"), "trial", "--controller", controller, "--case", "i", "--hardware", trial.hardware]
    args += ["--config-dir", str(trial.config_dir), "--out", str(trial.out), "--max-duration", str(max_duration)]
    args += ["--no-picture"]
    if trial.hardware == "real":
        args += ["--start", "none"]
    trial.process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        return _inject_and_judge(trial, inject, reason, diag, fault, untouched, met)
    finally:
        _stop(trial)


def _stop(trial: Trial) -> None:
    """Whatever happened, nothing of this trial outlives the test (a leftover would meet the next trial)."""
    for cleanup in trial.cleanups:
        with contextlib.suppress(Exception):
            cleanup()
    trial.cleanups.clear()
    for p in [*trial.extra, trial.process]:
        if p is None or p.poll() is not None:
            continue
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


def _inject_and_judge(
    trial: Trial,
    inject: Inject,
    reason: tuple[str, ...],
    diag: str | None,
    fault: tuple[str, ...],
    untouched: str,
    met: str,
) -> dict[str, float]:
    assert trial.process is not None
    w = trial.watcher
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline and trial.process.poll() is None:
        if w.status is not None and w.status.phase == 3:  # PHASE_RUNNING
            break
        time.sleep(0.05)
    assert trial.process.poll() is None, f"trial ended before the fault: {trial.process.communicate()[0][-3000:]}"
    assert w.status is not None and w.status.phase == 3, "trial never reached RUNNING"
    time.sleep(0.5)
    t_fault = time.monotonic()

    # the twin's own clock at the injection: a frozen controller freezes the lockstep twin's time too,
    # so its hold comes 100 ms of twin time later, however long that takes on the wall clock
    def twin_time() -> float | None:
        return _stamp(w.states) if trial.devices is None and w.states is not None else None

    sim_fault = twin_time()
    # the joint a stranger commands keeps the trial's position mode throughout: watched from here on by
    # every mode the bus writes to its servo (addr 11) or the twin reports, however short it lasted
    untouched_id = CFG_IDS[PITCH_NAMES.index(untouched)] if untouched else 0
    if untouched_id and trial.devices is not None:
        trial.devices.set_servo(untouched_id, "mode_writes", [])
    with w.lock:
        w.modes.clear()
    began = inject(trial)
    if began is not None:
        t_fault, sim_fault = began, twin_time()
    # safe state, watched from the injection on
    ids = list(CFG_IDS)
    safe_at = None
    why = ""
    while time.monotonic() < t_fault + SAFE_WITHIN + 30.0:
        states = w.states
        why = _servos_safe(trial.devices, ids) if trial.devices is not None else _twin_safe(states)
        if not why:
            safe_at = time.monotonic()
            if sim_fault is not None:  # judged on the twin's clock (see above)
                safe_at = t_fault + max(0.0, _stamp(states) - sim_fault)
            break
        time.sleep(0.01)
    output = trial.process.communicate(timeout=120)[0]
    t_end = time.monotonic()
    results = list(trial.out.glob("*/result.json"))
    assert results, output[-3000:]
    result = json.loads(results[0].read_text())
    assert result["outcome"] == "aborted", (result["outcome"], result["reason"], output[-2000:], _extra_output(trial))
    assert any(r in result["reason"] for r in reason), (result["reason"], output[-2000:])
    # the code result.json names (contract 1; the engine's own for a node death or a conflict)
    assert any(str(result.get("fault", "")).startswith(f) for f in fault), (result["reason"], result.get("fault"))
    figures = {"ended_after_s": t_end - t_fault}
    seen = [f for f in w.faults(t_fault - 0.2) if diag is not None and f[2].startswith(diag)]
    if met and not seen:
        # a stranger the supervisor names first can end the trial, and the hardware node with it, before
        # any of its samples or its graph entry reach the hardware node: then there was nothing to report
        logs = [*trial.out.glob("*/logs/dynamixel_bus_node.log"), *trial.out.glob("*/logs/mock_hardware_node.log")]
        assert logs, "no hardware node log"
        told = [p.name for p in logs if met in p.read_text(errors="replace")]
        assert not told, f"{told} logged {met!r} but /diagnostics never said {diag}: {w.faults(0.0)[-10:]}"
        figures["hardware_met_it"] = 0.0
    elif diag is not None:
        assert seen, (diag, w.faults(0.0)[-10:])
        figures["diagnostics_after_s"] = max(0.0, seen[0][0] - t_fault)
    assert safe_at is not None and safe_at - t_fault <= SAFE_WITHIN, why
    figures["safe_after_s"] = safe_at - t_fault
    # still safe once everything stopped: the watchdog armed (or tripped) on every servo with torque
    if trial.devices is not None:
        assert not _servos_safe(trial.devices, ids), _servos_safe(trial.devices, ids)
    if untouched and trial.devices is not None:
        writes = trial.devices.servos([untouched_id])[0].mode_writes
        assert set(writes) <= {3}, f"{untouched} (ID {untouched_id}) was switched to modes {writes}"
    elif untouched:
        with w.lock:
            modes = set(w.modes.get(untouched, set()))
        assert modes <= {3}, f"{untouched} reported modes {sorted(modes)}"
    return figures


@pytest.fixture
def robot(tmp_path: Path, watcher: Watcher) -> Iterator[Trial]:
    cfg = load_config(REPO_CONFIG)
    chain = ChainSpec.for_config(tmp_path / "ttyDXL", cfg)
    loads = dict.fromkeys(range(1, 21), 1.0)
    board = BoardSpec.for_config(tmp_path / "ttyACM", cfg, loads)
    with EmulatorHost(chain, board) as devices:
        config_dir = _config(tmp_path, chain.path, board.path)
        yield Trial(tmp_path, "real", config_dir, tmp_path / "runs", watcher, devices)


@pytest.fixture
def twin(tmp_path: Path, watcher: Watcher) -> Trial:
    return Trial(tmp_path, "sim", _config(tmp_path, None, None), tmp_path / "runs", watcher)


def _kill(executable: str) -> Inject:
    def inject(t: Trial) -> None:
        os.kill(t.pid_of(executable), signal.SIGKILL)

    return inject


def _interrupt(t: Trial) -> None:
    assert t.process is not None
    t.process.send_signal(signal.SIGINT)


def _stale_controller(t: Trial) -> None:
    pid = t.pid_of("controller_node")
    os.kill(pid, signal.SIGSTOP)  # alive but silent: a hung commander

    def resume() -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)

    t.cleanups.append(resume)


def _stranger(what: str) -> Inject:
    """Publish ``what`` (motor_commands or clock) from a process of its own (_stranger.py says why)."""

    def inject(t: Trial) -> float:
        p = subprocess.Popen(
            [sys.executable, str(STRANGER), what], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        t.extra.append(p)
        assert p.stdout is not None
        # "publishing" once its writer exists, as it sends the first message; a stranger that never gets
        # there fails the test in 60 s instead of hanging it
        ready, _, _ = select.select([p.stdout], [], [], 60.0)
        line = p.stdout.readline() if ready else ""
        if not line.startswith("publishing"):
            p.kill()
            raise AssertionError(line + p.communicate(timeout=30)[0][-1500:])
        return time.monotonic()

    return inject


def _second_supervisor(t: Trial) -> None:
    t.spawn(
        "supervisor_node",
        {
            "config_dir": str(t.config_dir),
            "hardware": t.hardware,
            "trial_dir": str(t.tmp / "second"),
            "start": "none",
            "use_sim_time": "true" if t.hardware == "sim" else "false",
        },
    )


def _second_bus_node(t: Trial) -> None:
    assert t.devices is not None and t.devices.chain is not None
    p = t.spawn("dynamixel_bus_node", {"config_dir": str(t.config_dir), "port": str(t.devices.chain.path)})
    t.cleanups.append(lambda: p.wait(timeout=30))


def _silence(*ids: int) -> Inject:
    def inject(t: Trial) -> None:
        assert t.devices is not None
        for sid in ids:
            t.devices.set_servo(sid, "no_reply", True)

    return inject


def _chain_break(t: Trial) -> None:
    assert t.devices is not None
    for sid in t.devices.order:
        if sid >= 11:
            t.devices.set_servo(sid, "no_reply", True)


def _cable_pull(t: Trial) -> None:
    assert t.devices is not None
    t.devices.chain_call("pull_cable")


def _overload(t: Trial) -> None:
    assert t.devices is not None
    t.devices.servo_call(5, "overload")


def _case(
    reason: str | tuple[str, ...], fault: str | tuple[str, ...], diag: str | None = None, **extra: Any
) -> dict[str, Any]:
    reasons = (reason,) if isinstance(reason, str) else reason
    faults = (fault,) if isinstance(fault, str) else fault
    return {"reason": reasons, "fault": faults, "diag": diag, **extra}


# fault -> (injection, what result.json and /diagnostics must say). Where two parts of the stack catch a
# fault (a second supervisor: the supervisor by /trial_status, the bus node by /motor_commands), the
# result names the first; /diagnostics must carry the hardware side's code in any case.
ROBOT_CASES: dict[str, tuple[Inject, dict[str, Any]]] = {
    "kill_bus": (_kill("dynamixel_bus_node"), _case("dynamixel_bus", "node_lost")),
    "kill_bridge": (_kill("fsr_imu_bridge_node"), _case("fsr_imu_bridge", "node_lost")),
    "kill_controller": (
        _kill("controller_node"),
        _case(
            ("controller_node exited", "dynamixel_bus: no command"), ("node_lost", "command_timeout"), "command_timeout"
        ),
    ),
    "kill_recorder": (_kill("recorder_node"), _case("recorder", "node_lost")),
    "kill_supervisor": (_kill("supervisor_node"), _case("supervisor exited", "supervisor")),
    "sigint": (_interrupt, _case("interrupted", "interrupted")),
    "servo_silent": (_silence(9), _case("dynamixel_bus: servo(s) silent", "servo_silent:9", "servo_silent:9")),
    "chain_break": (_chain_break, _case("dynamixel_bus: chain break", "chain_break:11", "chain_break:11")),
    "cable_pull": (_cable_pull, _case("dynamixel_bus", "port_lost", "port_lost")),
    "overload": (_overload, _case("dynamixel_bus: overload", "overload:5", "overload:5")),
    "stale_commander": (
        _stale_controller,
        _case(
            ("dynamixel_bus: no command", "no controller status"),
            ("command_timeout", "node_lost"),
            "command_timeout",
            controller="P+HC-tau",
        ),
    ),
    "second_supervisor": (
        _second_supervisor,
        _case(
            ("second trial supervisor", "2 nodes named /trial_supervisor"), ("second_supervisor", "foreign_commander")
        ),
    ),
    # the second node's start-up and its last words (up to 12 s, docs/safety.md) fit in the trial
    "second_bus_node": (_second_bus_node, _case("dynamixel_bus", "port_busy", "port_busy", max_duration=40.0)),
    # the stranger's 1.5 A goal for pitch_3 reaches no servo, even before the graph lists it (the token)
    "foreign_publisher": (
        _stranger("motor_commands"),
        _case("foreign", "foreign_commander", "foreign_commander", untouched="pitch_3", met="foreign commands refused"),
    ),
    "second_clock": (_stranger("clock"), _case("/clock", "second_clock")),
}

TWIN_CASES: dict[str, tuple[Inject, dict[str, Any]]] = {
    "kill_mock": (_kill("mock_hardware_node"), _case("mock_hardware", "node_lost")),
    "kill_controller": (
        _kill("controller_node"),
        _case(("controller_node exited", "mock_hardware: no command"), ("node_lost", "command_timeout")),
    ),
    "sigint": (_interrupt, _case("interrupted", "interrupted")),
    "stale_commander": (
        _stale_controller,
        _case(
            ("mock_hardware: no command", "no controller status"),
            ("command_timeout", "node_lost"),
            controller="P+HC-tau",
        ),
    ),
    "second_supervisor": (
        _second_supervisor,
        _case(
            ("second trial supervisor", "2 nodes named /trial_supervisor"), ("second_supervisor", "foreign_commander")
        ),
    ),
    # the stranger's 1.5 A goal for pitch_3 reaches no servo, even before the graph lists it (the token)
    "foreign_publisher": (
        _stranger("motor_commands"),
        _case("foreign", "foreign_commander", "foreign_commander", untouched="pitch_3", met="foreign commands refused"),
    ),
    "second_clock": (_stranger("clock"), _case("/clock", "second_clock")),
}


# `make test` runs the whole matrix, robot and twin (about 7 minutes on a loaded 2-core machine;
# docs/safety.md has its figures). SNAKE_FAULT_MATRIX=quick runs three rows, for a quick look while
# working on the safety layer.
QUICK = os.environ.get("SNAKE_FAULT_MATRIX", "") == "quick"
QUICK_CASES = ("stale_commander", "chain_break", "foreign_publisher")


def _selected(cases: dict[str, Any]) -> list[str]:
    return [c for c in cases if c in QUICK_CASES] if QUICK else list(cases)


@pytest.mark.parametrize("case", _selected(ROBOT_CASES))
def test_robot_fault(robot: Trial, case: str) -> None:
    inject, expect = ROBOT_CASES[case]
    FIGURES[f"robot.{case}"] = run_fault(robot, inject, **expect)
    print(f"robot {case}: {FIGURES[f'robot.{case}']}")


@pytest.mark.parametrize("case", _selected(TWIN_CASES))
def test_twin_fault(twin: Trial, case: str) -> None:
    inject, expect = TWIN_CASES[case]
    FIGURES[f"twin.{case}"] = run_fault(twin, inject, **expect)
    print(f"twin {case}: {FIGURES[f'twin.{case}']}")


def test_robot_full_disk(robot: Trial) -> None:
    """A small tmpfs holds the trial: filled during the trial, the recorder closes the bag complete and says so."""
    robot.out.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", str(robot.out)], check=False)
    assert mounted.returncode == 0, "cannot mount a tmpfs here (needs root)"
    try:
        filler = robot.out / "filler"

        def fill(t: Trial) -> None:
            # leave less than the recorder's margin (two chunks): the next write finds the disk full
            st = os.statvfs(t.out)
            free = st.f_bavail * st.f_frsize
            with filler.open("wb") as fh:
                fh.write(b"\0" * max(0, free - 600 * 1024))

        figures = run_fault(
            robot,
            fill,
            reason=("recorder: disk full", "recorder: bag write failed: disk full"),
            fault=("disk_full",),
            diag="disk_full",
        )
        FIGURES["robot.full_disk"] = figures
        bag = next(robot.out.glob("*/bag"))
        from rosbags.highlevel import AnyReader

        from snake_analysis.bag import snake_typestore

        with AnyReader([bag], default_typestore=snake_typestore()) as reader:
            assert sum(1 for _ in reader.messages()) > 100  # complete up to the fault, readable as it is
    finally:
        subprocess.run(["umount", "-l", str(robot.out)], check=False)
