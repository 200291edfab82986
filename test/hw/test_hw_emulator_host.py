"""The emulators in a process of their own: the real bus client and pyserial see them, faults go in through the host."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import serial

from snake_core.config import load_config
from snake_hw.dynamixel import control_table as ct
from snake_hw.dynamixel.client import DynamixelBus
from snake_hw.emulators.host import BoardSpec, ChainSpec, EmulatorHost, HostError, RemoteBoard, RemoteChain

CFG = load_config()
IDS = [*CFG.motors.pitch_ids, *CFG.motors.yaw_ids]


def test_the_bus_reads_a_hosted_chain_and_a_silenced_servo_goes_invalid(tmp_path: Path) -> None:
    spec = ChainSpec.for_config(tmp_path / "ttyDXL", CFG)
    with EmulatorHost(spec) as host:
        assert set(IDS) <= set(host.order)
        bus = DynamixelBus(CFG.motors, CFG.robot, port=str(spec.path))
        try:
            bus.open(enable_torque=True)
            r = bus.cycle(time.monotonic)
            assert r.valid.all()
            victim = CFG.motors.pitch_ids[2]
            host.set_servo(victim, "no_reply", True)
            for _ in range(5):
                r = bus.cycle(time.monotonic)
            valid = dict(zip(r.id, r.valid, strict=True))
            assert not valid[victim] and sum(valid.values()) == len(valid) - 1
            # the registers the bus wrote are what the host reports: torque on, the Bus Watchdog armed
            (s,) = host.servos([CFG.motors.pitch_ids[0]])
            assert s.torque and s.table[ct.BUS_WATCHDOG] > 0
        finally:
            bus.close()


def test_the_board_streams_lines_and_takes_its_loads_through_the_host(tmp_path: Path) -> None:
    spec = BoardSpec.for_config(tmp_path / "ttyACM", CFG, {1: 2.0})
    with EmulatorHost(board=spec) as host:
        with serial.Serial(str(spec.path), timeout=5.0) as port:
            port.reset_input_buffer()
            port.readline()  # the first may be a partial line
            line = port.readline()
            assert line.endswith(b"\n") and len(line) > 20, line
            host.board_call("set_load", 1, 0.0)
            host.board_call("pull_cable")
        with pytest.raises(HostError, match="cannot call board method"):
            host.board_call("voltages")


def test_a_refused_request_leaves_the_host_up_and_a_dead_host_is_named(tmp_path: Path) -> None:
    spec = ChainSpec(tmp_path / "ttyDXL", IDS[:3], CFG.motors.active_wheel_id)
    host = EmulatorHost(spec).start()
    try:
        with pytest.raises(HostError, match="cannot set servo attribute 'table'"):
            host.set_servo(IDS[0], "table", [])
        with pytest.raises(HostError, match="EmulatorError"):
            host.set_servo(250, "no_reply", True)  # a servo the chain does not have
        assert host.servos([IDS[0]])[0].id == IDS[0]
        assert host._proc is not None
        host._proc.kill()
        host._proc.wait(timeout=10)
        with pytest.raises(HostError, match="not running"):
            host.servos([IDS[0]])
    finally:
        host.stop()


def test_the_host_runs_ahead_of_the_nodes_where_it_may(tmp_path: Path) -> None:
    # devices on the robot are hardware of their own: a loaded machine must not starve their emulators
    import os

    mine = os.getpriority(os.PRIO_PROCESS, 0)
    with EmulatorHost(ChainSpec.for_config(tmp_path / "ttyDXL", CFG)) as host:
        theirs = os.getpriority(os.PRIO_PROCESS, host.pid)
    if os.geteuid() == 0:  # CI and this machine run as root (the full-disk row mounts a tmpfs too)
        assert theirs == max(-20, mine - 10)
    else:
        assert theirs == mine


def test_remote_views_read_fresh_registers_and_inject_through_the_host(tmp_path: Path) -> None:
    with EmulatorHost(ChainSpec.for_config(tmp_path / "ttyDXL", CFG)) as host:
        chain = RemoteChain(host)
        servo = chain.servo(IDS[0])
        servo.position = 2048 + 512
        assert servo.position == 2048 + 512 and not servo.torque
        bus = DynamixelBus(CFG.motors, CFG.robot, port=str(chain.path))
        try:
            bus.open(enable_torque=True)
            assert servo.torque  # a later read sees what the bus wrote since
            servo.overload()
            assert servo.hardware_error & 0x20 and not servo.torque
        finally:
            bus.close()
        with pytest.raises(HostError, match="cannot set servo attribute 'torque'"):
            servo.torque = True
        with pytest.raises(HostError, match="runs no board"):
            RemoteBoard(host)
