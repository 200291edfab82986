"""Start the nodes of a trial as processes, stop them in a safe order, and report what happened.

This is what ``snake trial`` runs where ``ros2 launch`` is not available (the PyPI wheels ship no
launch). ``snake_bringup/launch/trial.launch.py`` starts the same nodes with the same parameters on
a stock ROS install. Children run in their own session so a Ctrl-C reaches this launcher only: it
then interrupts the supervisor first (which ends the trial and leaves the motors safe), the
recorder next (so the bag closes complete), and the hardware side last.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from snake_bringup.engine import ABORTED, ResultError, TrialResult, bag_metadata, make_result, trial_id, utc_now
from snake_bringup.monitor import Console, LogTail, Snapshot, log_event

if TYPE_CHECKING:
    from snake_bringup.watch_node import TrialWatch
from snake_core.config import SnakeConfig
from snake_core.signals import TOKEN_PARAM
from snake_hw.network import ros_environment

EXIT_NO_RESULT = 4  # the supervisor's exit code when it could not write result.json
STOP_TIMEOUT = 10.0  # s a node gets to exit after SIGINT before it is killed
PR_SET_PDEATHSIG = 1  # prctl(2): the signal a child gets when its parent dies
PHASE_RUNNING = 3  # snake_msgs/TrialStatus.PHASE_RUNNING


def last_error(log: Path) -> str:
    """The last ERROR or FATAL line a node logged, without its epoch stamp ('' when none)."""
    try:
        lines = log.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    for raw in reversed(lines):
        event = log_event(raw)
        if event is not None and event[0] in ("ERROR", "FATAL"):
            return event[2]
    return ""


def _interrupt_when_orphaned() -> None:
    """In the child, before exec: if the launcher dies (even by SIGKILL), the node gets SIGINT and stops.

    The nodes run in their own session so that Ctrl-C reaches the launcher alone; without this a
    killed launcher would leave them running (a twin spinning a core forever).
    """
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGINT)


class LaunchError(Exception):
    """A node of the trial could not be found or started."""


def find_executable(package: str, name: str) -> str:
    """A node's executable: beside this Python (the venv), or where ``ros2 run`` looks (lib/<package>)."""
    beside = Path(sys.executable).with_name(name)
    if beside.is_file():
        return str(beside)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / package / name
        if prefix and candidate.is_file():
            return str(candidate)
    found = shutil.which(name)
    if found:
        return found
    raise LaunchError(f"cannot find the executable {name} of package {package} (is the workspace built and sourced?)")


@dataclass
class NodeSpec:
    """One node: its package, executable and ROS parameters."""

    package: str
    executable: str
    params: dict[str, object] = field(default_factory=dict)

    def argv(self) -> list[str]:
        args = [find_executable(self.package, self.executable), "--ros-args"]
        for key, value in self.params.items():
            if isinstance(value, bool):
                text = "true" if value else "false"
            elif isinstance(value, (list, dict)):
                text = json.dumps(value)
            else:
                text = str(value)
            args += ["-p", f"{key}:={text}"]
        return args


@dataclass
class TrialPlan:
    """Everything ``snake trial`` needs to start one trial."""

    controller: str
    case: str
    hardware: str = "sim"
    seed: int = 0
    out: Path = Path("runs")
    config_dir: Path | None = None
    start: str = ""  # "" picks settle on the twin, climb on the robot
    real_time: bool = False
    max_duration: float = 0.0
    record: bool = True
    # the trial's command token (docs/safety.md): its commanders send it, its hardware node wants it; the
    # prefix keeps `-p command_token:=...` a string (ROS would read all-digit hex, or 12e345, as a number)
    token: str = field(default_factory=lambda: f"trial-{secrets.token_hex(8)}")

    @property
    def trial_id(self) -> str:
        return trial_id(self.controller, self.case, self.seed).name

    run_name: str = ""  # the trial's folder under ``out``; see claim_folder()

    @property
    def folder(self) -> str:
        return trial_id(self.controller, self.case, self.seed).folder

    @property
    def trial_dir(self) -> Path:
        return self.out / (self.run_name or self.folder)

    def claim_folder(self) -> Path:
        """A folder of its own for this run: a bag is never overwritten, so a repeat gets a suffix."""
        name, n = self.folder, 1
        while (self.out / name).exists():
            n += 1
            name = f"{self.folder}-{n}"
        self.run_name = name
        self.trial_dir.mkdir(parents=True)
        return self.trial_dir

    def nodes(self, config: SnakeConfig) -> list[NodeSpec]:
        sim = self.hardware == "sim"
        common: dict[str, object] = {"use_sim_time": sim}
        if self.config_dir is not None:
            common["config_dir"] = str(self.config_dir)
        start = self.start or ("settle" if sim else "climb")
        ident = trial_id(self.controller, self.case, self.seed)
        metadata = bag_metadata(ident, config, hardware=self.hardware, runner="ros", config_dir=self.config_dir)
        specs = []
        token = {TOKEN_PARAM: self.token}
        if self.record:
            specs.append(
                NodeSpec(
                    "snake_bringup",
                    "recorder_node",
                    {**common, "output": str(self.trial_dir / "bag"), "metadata": json.dumps(metadata)},
                )
            )
        # robot_description, TF and markers (docs/interfaces.md): up before the hardware publishes
        specs.append(NodeSpec("snake_bringup", "robot_state_node", dict(common)))
        if sim:
            specs.append(
                NodeSpec(
                    "snake_hw",
                    "mock_hardware_node",
                    {
                        **common,
                        **token,
                        "use_sim_time": False,
                        "case": self.case,
                        "seed": self.seed,
                        "lockstep": not self.real_time,
                        # the supervisor runs the start sequence through /twin/settle, inside the trial
                        "auto_start": start != "settle",
                        "placement": "behind_bump" if start == "climb" else "trackway",
                    },
                )
            )
        else:
            # managed nodes, left unconfigured: the supervisor configures and activates them (lifecycle)
            specs.append(NodeSpec("snake_hw", "dynamixel_bus_node", {**common, **token, "autostart": False}))
            specs.append(NodeSpec("snake_hw", "fsr_imu_bridge_node", {**common, "autostart": False}))
        specs.append(
            NodeSpec("snake_controllers", "controller_node", {**common, **token, "controller": self.controller})
        )
        supervisor = {
            **common,
            **token,
            "controller": self.controller,
            "case": self.case,
            "seed": self.seed,
            "hardware": self.hardware,
            "trial_dir": str(self.trial_dir),
            "start": start,
            "max_duration": float(self.max_duration),
        }
        specs.append(NodeSpec("snake_bringup", "supervisor_node", supervisor))
        return specs


@dataclass
class Running:
    spec: NodeSpec
    process: subprocess.Popen[bytes]
    log: Path


class TrialLauncher:
    """Runs a TrialPlan's nodes until the supervisor exits."""

    def __init__(self, plan: TrialPlan, config: SnakeConfig, echo: bool = False, console: Console | None = None):
        self.plan = plan
        self.config = config
        self.echo = echo
        self.console = console  # the operator's view: live status, node warnings (snake_bringup.monitor)
        self.running: list[Running] = []
        self.interrupted = False
        self.died: str | None = None
        self.died_after_end = False
        self.port_fault: str | None = None  # a hardware node could not open its port before the trial ran
        self._tails: dict[str, LogTail] = {}
        self._watch: TrialWatch | None = None

    def _say(self, text: str) -> None:
        if self.console is not None:
            self.console.line(text)
        else:
            print(text, file=sys.stderr)

    def _start_watch(self) -> None:
        if self.console is None:
            return
        try:
            from snake_bringup.watch_node import TrialWatch

            self._watch = TrialWatch()
        except Exception as exc:  # no live view is no reason to refuse the trial
            self._say(f"snake trial: no live status ({type(exc).__name__}: {exc})")

    def _observe(self, supervisor: Running) -> bool:
        """Status line, node warnings (each repeat rate-limited), a port fault; True to end the trial now."""
        if self.console is None:
            return False
        for r in self.running:
            tail = self._tails.setdefault(r.spec.executable, LogTail(r.log))
            for raw in tail.lines():
                event = log_event(raw)
                if event is not None:
                    level, node, text = event
                    self.console.line(f"  {node} {level}: {text}")
        snap = self._watch.snapshot() if self._watch is not None else Snapshot()
        self.console.status(snap)
        fault = self._watch.port_fault() if self._watch is not None else None
        if fault and self.port_fault is None and self.plan.hardware == "real" and snap.phase != PHASE_RUNNING:
            self.port_fault = fault
            self._say(f"snake trial: {fault}; ending the trial (nothing moved)")
            return True
        return False

    def _spawn(self, spec: NodeSpec, log_dir: Path) -> Running:
        log = log_dir / f"{spec.executable}.log"
        handle = log.open("wb")
        env = dict(os.environ)
        env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
        if self.plan.hardware == "real":
            # the robot path is private: its own domain, discovery on this host or named peers (docs/safety.md)
            env.update(ros_environment(self.config.network))
            env.pop("ROS_LOCALHOST_ONLY", None)  # the deprecated switch would override the range
        process = subprocess.Popen(
            spec.argv(),
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=env,
            preexec_fn=_interrupt_when_orphaned if sys.platform.startswith("linux") else None,  # noqa: PLW1509
        )
        return Running(spec, process, log)

    def run(self) -> TrialResult:
        plan = self.plan
        if not plan.run_name:
            plan.claim_folder()
        log_dir = plan.trial_dir / "logs"
        log_dir.mkdir(exist_ok=True)
        wall_start = time.monotonic()
        previous = signal.signal(signal.SIGINT, self._on_sigint)
        # a terminated launcher ends the trial the same way as Ctrl-C
        previous_term = signal.signal(signal.SIGTERM, self._on_sigint)
        try:
            self._start_watch()
            for spec in plan.nodes(self.config):
                self.running.append(self._spawn(spec, log_dir))
                time.sleep(0.2)  # the recorder first, so it sees every publisher appear
            supervisor = self.running[-1]
            sent_interrupt = False
            while supervisor.process.poll() is None:
                for r in self.running[:-1]:
                    code = r.process.poll()
                    if code is not None and self.died is None:
                        # a node gone before the trial ended: end it now, and say which one went and why
                        why = last_error(r.log)
                        self.died = f"{r.spec.executable} exited with code {code}" + (
                            f": {why}" if why else f" (see {r.log})"
                        )
                        self.died_after_end = (plan.trial_dir / "result.json").exists()
                        if not self.died_after_end:
                            self._say(f"snake trial: {self.died}; ending the trial")
                end_now = self._observe(supervisor)
                if (self.interrupted or (self.died and not self.died_after_end) or end_now) and not sent_interrupt:
                    supervisor.process.send_signal(signal.SIGINT)
                    sent_interrupt = True
                time.sleep(0.1)
        finally:
            if self.console is not None:
                self.console.close()
            self._stop_all()
            if self._watch is not None:
                self._watch.close()
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGTERM, previous_term)
        return self._result(wall_start)

    def _result(self, wall_start: float) -> TrialResult:
        """The supervisor's result; the launcher's own only where the supervisor left none or was cut short.

        A node's death replaces the reason only when the launcher's own interrupt is what ended the trial
        ("interrupted (SIGINT)" sent because the node died); a reason the supervisor found itself (a fault,
        an end rule) stands, and a node that dies after the trial ended (a crash on exit) changes nothing.
        """
        plan = self.plan
        result_path = plan.trial_dir / "result.json"
        if result_path.exists():
            result = TrialResult.read(plan.trial_dir)
            if (
                self.died
                and not self.died_after_end
                and not self.interrupted
                and result.reason.startswith("interrupted")
            ):
                result.reason = self.died
                result.fault = "node_lost"
                result.write(plan.trial_dir)
            elif self.port_fault and not self.interrupted and result.reason.startswith("interrupted"):
                result.reason = self.port_fault
                result.fault = "port_lost"
                result.write(plan.trial_dir)
            return result
        code = self.running[-1].process.returncode if self.running else None
        if code == EXIT_NO_RESULT:
            raise ResultError(f"the supervisor could not write {result_path} (see {self.running[-1].log})")
        reason = self.died or f"supervisor exited with code {code} before writing a result"
        result = make_result(
            trial_id(plan.controller, plan.case, plan.seed),
            self.config,
            hardware=plan.hardware,
            outcome=ABORTED,
            reason=reason,
            started_at=utc_now(),
            wall_time=time.monotonic() - wall_start,
            fault="node_lost" if self.died else "supervisor",
        )
        result.write(plan.trial_dir)
        return result

    def _on_sigint(self, _signum: int, _frame: object) -> None:
        if self.interrupted:
            print("snake trial: interrupted again; stopping every node now", file=sys.stderr)
            for r in self.running:
                if r.process.poll() is None:
                    r.process.send_signal(signal.SIGINT)
        self.interrupted = True

    def _stop_all(self) -> None:
        """Supervisor, recorder, controller, hardware: each interrupted, then waited for, then killed."""
        order = [r for r in self.running if r.spec.executable == "supervisor_node"]
        order += [r for r in self.running if r.spec.executable == "recorder_node"]
        order += [r for r in self.running if r.spec.package == "snake_controllers"]
        order += [r for r in self.running if r.spec.package == "snake_hw"]
        order += [r for r in self.running if r not in order]  # the robot state publisher, last
        for r in order:
            if r.process.poll() is None:
                r.process.send_signal(signal.SIGINT)
                try:
                    r.process.wait(timeout=STOP_TIMEOUT)
                except subprocess.TimeoutExpired:
                    print(
                        f"snake trial: {r.spec.executable} did not stop in {STOP_TIMEOUT:.0f} s; killed",
                        file=sys.stderr,
                    )
                    r.process.kill()
                    r.process.wait()
