"""The bus node process against the emulated servo chain, over real rclpy/Fast DDS and real dynamixel-sdk on a pty."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import pytest

from snake_core.config import load_config
from snake_hw.dynamixel import control_table as ct
from snake_hw.emulators.host import hosted_chain
from snake_msgs.msg import MotorCommand
from snake_msgs.srv import RebootMotors, SetOperatingMode, SetTorque

pytestmark = pytest.mark.ros

CFG = load_config()
PITCH = list(CFG.motors.pitch_ids)


@pytest.fixture
def chain(tmp_path: Path):
    # in a process of its own: as threads of this test process the servos starved with it under load
    with hosted_chain(tmp_path / "ttyDXL", CFG) as c:
        c.servo(PITCH[0]).position = 2048 + 512  # pitch_1 at +pi/4
        c.servo(PITCH[1]).position = 2048 - 256  # pitch_2 at -pi/8
        yield c


def _bus(start_node, chain, config_copy, **extra: str):
    params = {
        "port": str(chain.path),
        "config_dir": str(config_copy),
        "diagnostics_period": "0.5",
        # the test listener is this bus's commander (contract 4: only named nodes may command)
        "commanders": "[/hw_test_listener]",
        **extra,
    }
    return start_node("dynamixel_bus_node", params)


class Commander:
    """Re-publishes the last command every 20 ms, as a live controller does, so goals do not time out."""

    def __init__(self, listener) -> None:
        self.listener = listener
        self.msg: MotorCommand | None = None
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def send(self, names, modes, goals) -> None:
        self.msg = MotorCommand(name=list(names), mode=list(modes), goal=[float(g) for g in goals])
        self.listener.commands.publish(self.msg)

    def _run(self) -> None:
        while self.running:
            if self.msg is not None:
                self.listener.commands.publish(self.msg)
            time.sleep(0.02)

    def stop(self) -> None:
        self.running = False
        self.thread.join(timeout=1.0)


def _latest(listener, since: float = 0.0):
    states = listener.get("/motor_states", since)
    return states[-1] if states else None


def _valid_state(listener, since: float = 0.0):
    return listener.wait_for(lambda: [m for m in listener.get("/motor_states", since) if all(m.valid)], 15.0)


def _command(listener, names, modes, goals):
    listener.commands.publish(MotorCommand(name=list(names), mode=list(modes), goal=[float(g) for g in goals]))


def test_states_rate_commands_modes_and_nan(listener, start_node, chain, config_copy) -> None:
    node = _bus(start_node, chain, config_copy)
    assert _valid_state(listener), "no all-valid /motor_states from the bus node"
    t0 = time.monotonic()
    time.sleep(1.5)
    states = listener.get("/motor_states", t0)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 20.0 < rate < 40.0, f"/motor_states at {rate:.1f} Hz, configured 31 Hz"
    m = states[-1]
    assert m.name[:3] == ["pitch_1", "pitch_2", "pitch_3"] and len(m.name) == 19
    i1, i2 = m.name.index("pitch_1"), m.name.index("pitch_2")
    # torque went on with goal = present, so the joints have not moved from where they were
    assert m.position[i1] == pytest.approx(math.pi / 4, abs=2e-3)
    assert m.position[i2] == pytest.approx(-math.pi / 8, abs=2e-3)
    assert chain.servo(PITCH[0]).table[ct.RETURN_DELAY_TIME] == 0
    # 100 ms in 20 ms steps (a starved test process may see a trip, re-armed at the next cycle)
    assert listener.wait_for(lambda: chain.servo(PITCH[0]).table[ct.BUS_WATCHDOG] == 5, 3.0)
    assert all(m.torque_enabled)

    # a position goal, clamped to the joint limit where it exceeds it, and a switch to current mode
    commander = Commander(listener)
    commander.send(["pitch_1", "pitch_2", "pitch_3"], [3, 0, 3], [0.2, 0.5, 50.0])
    ok = listener.wait_for(
        lambda: (s := _latest(listener)) is not None and abs(s.position[i1] - 0.2) < 0.01 and s.operating_mode[i2] == 0,
        5.0,
    )
    assert ok, f"goal not reached or mode not switched: {_latest(listener)}"
    s2 = chain.servo(PITCH[1])
    assert s2.table[ct.OPERATING_MODE] == 0 and s2.torque
    assert s2.get(ct.GOAL_CURRENT, 2, signed=True) == round(0.5 / ct.AMPERE_PER_UNIT)
    upper = CFG.robot.joint_limits.upper[2]
    assert chain.servo(PITCH[2]).get(ct.GOAL_POSITION, 4, signed=True) == 2048 + round(upper / ct.RAD_PER_TICK)

    # a NaN goal is refused as a whole, named, and the servo keeps its goal
    before = chain.servo(PITCH[2]).get(ct.GOAL_POSITION, 4, signed=True)
    t1 = time.monotonic()
    _command(listener, ["pitch_1", "pitch_3"], [3, 3], [0.0, math.nan])
    loop = listener.wait_for(
        lambda: [s for s in listener.statuses("dynamixel_bus: loop", t1) if "pitch_3" in s.message], 5.0
    )
    assert loop and "not finite" in loop[-1].message
    assert chain.servo(PITCH[2]).get(ct.GOAL_POSITION, 4, signed=True) == before
    assert abs(_latest(listener).position[i1] - 0.2) < 0.01
    commander.stop()  # the commander falls silent: its goals time out into position hold
    assert listener.wait_for(lambda: s2.table[ct.OPERATING_MODE] == 3, 3.0), "current-mode joint never held"

    # back to position mode through the service: torque off, change, torque restored
    res = listener.call(SetOperatingMode, "/motors/set_mode", SetOperatingMode.Request(name=["pitch_2"], mode=3))
    assert res.success, res.message
    assert s2.table[ct.OPERATING_MODE] == 3 and s2.torque
    res = listener.call(SetTorque, "/motors/set_torque", SetTorque.Request(name=["pitch_4"], enable=False))
    assert res.success and not chain.servo(PITCH[3]).torque
    assert listener.wait_for(lambda: chain.servo(PITCH[3]).table[ct.BUS_WATCHDOG] == 5, 3.0)  # armed, torque off
    out = node.stop()
    # shutdown policy 'hold': torque stays on, goal = present angle, the watchdog stays armed (or has tripped)
    s1 = chain.servo(PITCH[0])
    assert s1.torque and s1.table[ct.BUS_WATCHDOG] in (5, 0xFF), out
    assert abs(s1.get(ct.GOAL_POSITION, 4, signed=True) - s1.position) < 3


def test_faults_reported_within_a_cycle_and_recovered(listener, start_node, chain, config_copy) -> None:
    _bus(start_node, chain, config_copy)
    assert _valid_state(listener)
    period = 1.0 / CFG.motors.rate
    i4 = 3

    def reported(since: float, joint: str, level: int, text: str = ""):
        return [
            s
            for s in listener.statuses(f"dynamixel_bus: {joint}", since)
            if int.from_bytes(s.level, "little") >= level and text in s.message
        ]

    def first_invalid(since: float, index: int):
        return [m for m in listener.get("/motor_states", since) if not m.valid[index]]

    def stamp(msg) -> float:
        return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    # a servo that stops answering
    t = time.monotonic()
    chain.servo(PITCH[3]).no_reply = True
    assert listener.wait_for(lambda: first_invalid(t, i4), 3.0)
    diag = listener.wait_for(lambda: reported(t, "pitch_4", 1), 3.0)
    assert diag, "silent servo not on /diagnostics"
    arrays = [
        a for a in listener.get("/diagnostics", t) if any("pitch_4" in s.name and s.level != b"\x00" for s in a.status)
    ]
    assert stamp(arrays[0]) - stamp(first_invalid(t, i4)[0]) <= period + 1e-3
    # the other servos keep reading (a cycle lost whole to a starved test process aside)
    assert any(sum(m.valid) == len(m.valid) - 1 for m in first_invalid(t, i4))
    chain.servo(PITCH[3]).no_reply = False
    assert listener.wait_for(lambda: (s := _latest(listener)) is not None and s.valid[i4], 3.0)

    # a corrupted status packet: the reading is not used and the servo is flagged
    t = time.monotonic()
    chain.servo(PITCH[5]).bad_crc = True
    assert listener.wait_for(lambda: first_invalid(t, 5), 3.0)
    assert listener.wait_for(lambda: reported(t, "pitch_6", 1), 3.0)
    chain.servo(PITCH[5]).bad_crc = False

    # overload: the alert bit, Hardware Error Status decoded, torque cut; reboot restores mode, goal, torque
    t = time.monotonic()
    goal = chain.servo(PITCH[6]).get(ct.GOAL_POSITION, 4, signed=True)
    chain.servo(PITCH[6]).overload()
    assert listener.wait_for(lambda: reported(t, "pitch_7", 2, "overload"), 3.0)
    state = listener.wait_for(lambda: [m for m in listener.get("/motor_states", t) if m.hardware_error[6] & 0x20], 3.0)
    assert state and state[-1].alert[6]
    res = listener.call(RebootMotors, "/motors/reboot", RebootMotors.Request(name=[]))
    assert res.success and res.rebooted == ["pitch_7"], res.message
    s7 = chain.servo(PITCH[6])
    assert s7.torque and s7.hardware_error == 0 and s7.get(ct.GOAL_POSITION, 4, signed=True) == goal
    t = time.monotonic()
    assert listener.wait_for(lambda: reported(t, "pitch_7", 0) and not reported(t, "pitch_7", 2), 3.0)

    # the USB cable is pulled: reported at once, motors stop by their watchdog, back after replug
    t = time.monotonic()
    chain.pull_cable()
    down = listener.wait_for(
        lambda: [s for s in listener.statuses("dynamixel_bus: loop", t) if s.level == b"\x02"], 3.0
    )
    assert down, "pulled cable not reported"
    time.sleep(0.3)
    assert chain.servo(PITCH[0]).table[ct.BUS_WATCHDOG] == 0xFF  # tripped: the servos stopped themselves
    chain.plug_cable()
    t = time.monotonic()
    assert _valid_state(listener, t), "no valid states after the cable came back"
    assert chain.servo(PITCH[0]).table[ct.BUS_WATCHDOG] == 5 and chain.servo(PITCH[0]).torque
    loop = listener.wait_for(
        lambda: [s for s in listener.statuses("dynamixel_bus: loop", t) if s.level == b"\x00"], 3.0
    )
    values = {kv.key: kv.value for kv in loop[-1].values}
    assert int(values["reopens"]) >= 1 and int(values["comm_errors"]) > 0


def test_missing_servo_at_start_is_named_and_retried(listener, start_node, chain, config_copy) -> None:
    chain.servo(PITCH[4]).no_reply = True
    _bus(start_node, chain, config_copy)
    diag = listener.wait_for(lambda: [s for s in listener.statuses("dynamixel_bus: loop") if "ID 9" in s.message], 10.0)
    assert diag and "pitch_5" in diag[-1].message
    assert not any(chain.servo(i).torque for i in PITCH)  # nothing was enabled on an incomplete bus
    chain.servo(PITCH[4]).no_reply = False
    assert _valid_state(listener), "bus did not come up once the servo answered"


def test_a_silent_commander_leaves_position_hold_within_the_timeout(listener, start_node, chain, config_copy) -> None:
    """Item 2 of issue 10: a current goal lives command_timeout (100 ms), then position hold at the present angle."""
    _bus(start_node, chain, config_copy)
    assert _valid_state(listener)
    s2 = chain.servo(PITCH[1])
    t0 = time.monotonic()
    _command(listener, ["pitch_2"], [0], [0.4])

    def stamps(mode: int, after: float = 0.0) -> list[float]:
        out = []
        for m in listener.get("/motor_states", t0):
            t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            if m.operating_mode[1] == mode and t > after:
                out.append(t)
        return out

    current = listener.wait_for(lambda: stamps(0), 1.0)
    for _ in range(4):  # one-shot commands: a new subscription may not have matched yet
        if current:
            break
        _command(listener, ["pitch_2"], [0], [0.4])
        current = listener.wait_for(lambda: stamps(0), 1.0)
    assert current, [s.message for s in listener.statuses("dynamixel_bus: loop")][-3:]
    held = listener.wait_for(lambda: stamps(3, current[0]), 5.0)
    assert held, "still in current mode"
    held_after = held[0] - current[0]  # on the bus node's clock, from the first reading in current mode
    assert listener.wait_for(lambda: s2.torque, 3.0), "held limp, not in position hold"
    assert listener.wait_for(lambda: s2.table[ct.BUS_WATCHDOG] == 5, 3.0)
    assert abs(s2.get(ct.GOAL_POSITION, 4, signed=True) - s2.position) < 40  # held where it was, not at 0
    loop = listener.wait_for(
        lambda: [
            s
            for s in listener.statuses("dynamixel_bus: loop")
            if s.level == b"\x02" and any(kv.key == "fault" and kv.value == "command_timeout" for kv in s.values)
        ],
        3.0,
    )
    assert loop, "command timeout not on /diagnostics"
    # the timeout (0.1 s) plus a few 32 ms cycles, with room for a loaded machine
    assert held_after < 1.0, f"held {held_after:.2f} s after the current goal was seen (timeout 0.1 s)"
    # a fresh command clears the fault
    _command(listener, ["pitch_2"], [3], [0.0])
    t = time.monotonic()
    assert listener.wait_for(
        lambda: [s for s in listener.statuses("dynamixel_bus: loop", t) if s.level == b"\x00"], 3.0
    )


def test_a_foreign_commander_is_refused_and_named(listener, start_node, chain, config_copy, ros_context) -> None:
    import rclpy

    from snake_ros import topics

    _bus(start_node, chain, config_copy)
    assert _valid_state(listener)
    intruder = rclpy.create_node("intruder", context=ros_context)
    try:
        pub = intruder.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
        goal = chain.servo(PITCH[2]).get(ct.GOAL_POSITION, 4, signed=True)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            pub.publish(MotorCommand(name=["pitch_3"], mode=[0], goal=[1.0]))
            time.sleep(0.05)
        foreign = [
            s
            for s in listener.statuses("dynamixel_bus: loop")
            if any(kv.key == "fault" and kv.value == "foreign_commander" for kv in s.values)
        ]
        assert foreign and "/intruder" in foreign[-1].message
        s3 = chain.servo(PITCH[2])
        assert s3.table[ct.OPERATING_MODE] == 3 and s3.get(ct.GOAL_POSITION, 4, signed=True) == goal
    finally:
        intruder.destroy_node()


def test_a_command_without_the_trial_token_never_reaches_a_servo(listener, start_node, chain, config_copy) -> None:
    """From an allowed node name, so the graph sees nothing wrong: a stranger's first samples look like this."""
    _bus(start_node, chain, config_copy, command_token="trial-abc")
    assert _valid_state(listener)
    s3 = chain.servo(PITCH[2])

    def send(token: str, mode: int, goal: float) -> None:
        msg = MotorCommand(name=["pitch_3"], mode=[mode], goal=[goal])
        msg.header.frame_id = token
        listener.commands.publish(msg)

    def faults(since: float) -> list[tuple[str, object]]:
        out = []
        for s in listener.statuses("dynamixel_bus: loop", since):
            code = next((kv.value for kv in s.values if kv.key == "fault"), "")
            out.append((code, s))
        return out

    def foreign(since: float) -> list:
        return [s for code, s in faults(since) if code == "foreign_commander"]

    # the trial's own position goal is taken (and the subscription has matched)
    for _ in range(50):
        send("trial-abc", 3, 0.2)
        if s3.get(ct.GOAL_POSITION, 4, signed=True) != 2048:
            break
        time.sleep(0.05)
    assert s3.get(ct.GOAL_POSITION, 4, signed=True) != 2048, "the trial's command was not taken"
    s3.mode_writes = []
    t0 = time.monotonic()
    deadline = t0 + 1.5
    while time.monotonic() < deadline:  # a stranger's current goal, and a second trial's
        send("" if time.monotonic() < t0 + 1.0 else "trial-xyz", 0, 1.0)
        time.sleep(0.02)
    assert 0 not in s3.mode_writes and s3.table[ct.OPERATING_MODE] == 3, s3.mode_writes
    seen = listener.wait_for(lambda: foreign(t0), 3.0)
    assert seen and "command token" in seen[0].message, [s.message for s in listener.statuses("dynamixel_bus: loop")]
    assert seen[0].level == b"\x01"  # WARN: the supervisor names the conflict and ends the trial
    # a second after the last stranger's command the refusal ends (the joint stays held: a command timeout)
    t1 = time.monotonic()
    assert listener.wait_for(lambda: [c for c, _s in faults(t1) if c != "foreign_commander"], 5.0)
    for _ in range(50):
        send("trial-abc", 0, 0.1)
        if s3.table[ct.OPERATING_MODE] == 0:
            break
        time.sleep(0.05)
    assert s3.table[ct.OPERATING_MODE] == 0, "the trial's own current goal was refused after the stranger left"


def test_a_second_bus_node_on_the_port_is_refused(listener, start_node, chain, config_copy) -> None:
    _bus(start_node, chain, config_copy)
    assert _valid_state(listener)
    second = _bus(start_node, chain, config_copy)
    assert second.proc.wait(timeout=30) == 2
    out = second.stop()
    assert "in use by" in out and "second bus node" in out, out
    busy = [
        s
        for s in listener.statuses("dynamixel_bus: loop")
        if any(kv.key == "fault" and kv.value == "port_busy" for kv in s.values)
    ]
    assert busy, "the refused node did not say so on /diagnostics"
    t = time.monotonic()
    assert _valid_state(listener, t), "the first bus node stopped streaming"


@pytest.mark.parametrize(
    ("param", "text"),
    [("rate:=-5", "parameter rate: -5 Hz is out of range"), ("diagnostics_period:=0.0", "busy loop")],
)
def test_bad_parameters_get_a_message(config_copy, param: str, text: str) -> None:
    import subprocess
    import sys

    exe = str(Path(sys.executable).with_name("dynamixel_bus_node"))
    run = subprocess.run(
        [exe, "--ros-args", "-p", f"config_dir:={config_copy}", "-p", param],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 2 and text in run.stderr and "Traceback" not in run.stderr + run.stdout, run.stderr
