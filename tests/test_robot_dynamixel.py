"""The dynamixel backend through the real dynamixel-sdk against an MX-64 emulator on a pty.

The emulator speaks Protocol 1.0 on the master side of a pseudo-terminal (ping, read, write,
checksums, status error bits, goal → present position at the moving speed); the SDK opens the
slave side as its serial port. Fault injection: corrupted and missing status packets.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from collections.abc import Iterator
from dataclasses import dataclass, field

import dynamixel_sdk as sdk
import numpy as np
import pytest
from dynamixel_sdk import port_handler

from icac.robot_worker.config import RobotConfig
from icac.robot_worker.dynamixel_backend import (
    ADDR_GOAL_POSITION,
    ADDR_MOVING_SPEED,
    ADDR_PRESENT_POSITION,
    ADDR_TORQUE_ENABLE,
    ADDR_TORQUE_LIMIT,
    DynamixelBus,
    DynamixelRobot,
    servo_to_ticks,
    speed_units,
    ticks_to_servo,
)
from icac.robot_worker.interface import RobotError

PING, READ, WRITE = 1, 2, 3
ERR_ANGLE, ERR_CHECKSUM, ERR_INSTRUCTION = 2, 16, 64
MX64_MAX_RPM = 63.0  # moving speed 0: the servo's maximum


def checksum(body: bytes) -> int:
    return ~sum(body) & 0xFF


@dataclass
class Servo:
    """An MX-64's control table (Protocol 1.0 addresses) and its motion."""

    table: bytearray = field(default_factory=lambda: bytearray(74))
    moved_at: float = field(default_factory=time.monotonic)
    present: float = 2048.0  # ticks, continuous

    def __post_init__(self) -> None:
        self.put(0, 310)  # model number: MX-64
        self.put(6, 0)  # CW angle limit
        self.put(8, 4095)  # CCW angle limit
        self.put(30, 2048)
        self.put(36, 2048)

    def get(self, address: int) -> int:
        return self.table[address] | self.table[address + 1] << 8

    def put(self, address: int, value: int) -> None:
        self.table[address : address + 2] = bytes((value & 0xFF, value >> 8))

    def advance(self, now: float) -> None:
        """Move present towards goal at the moving speed (0.114 rpm units) while torque is on."""
        dt, self.moved_at = now - self.moved_at, now
        if not self.table[ADDR_TORQUE_ENABLE]:
            return
        units = self.get(ADDR_MOVING_SPEED)
        rpm = units * 0.114 if units else MX64_MAX_RPM
        step = rpm * 4096 / 60 * dt
        gap = self.get(ADDR_GOAL_POSITION) - self.present
        self.present += max(-step, min(step, gap))
        self.put(ADDR_PRESENT_POSITION, round(self.present))
        self.table[46] = int(abs(self.get(ADDR_GOAL_POSITION) - self.present) > 1)  # moving


class MX64Emulator:
    """Answers Protocol 1.0 instruction packets on a pty master, one servo per id."""

    def __init__(self, ids: tuple[int, ...]) -> None:
        self.servos = {i: Servo() for i in ids}
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        self._slave = slave
        self.corrupt = 0  # status packets to send with a wrong checksum
        self.mute = 0  # status packets to swallow
        self.packets: list[bytes] = []  # every valid instruction packet received
        self.bad_checksums = 0
        self._buf = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        os.close(self.master)
        os.close(self._slave)

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.02)
            if ready:
                self._buf += os.read(self.master, 512)
                while (packet := self._take_packet()) is not None:
                    self._handle(packet)

    def _take_packet(self) -> bytes | None:
        start = self._buf.find(b"\xff\xff")
        if start < 0:
            self._buf.clear()
            return None
        del self._buf[:start]
        if len(self._buf) < 4 or len(self._buf) < self._buf[3] + 4:
            return None
        n = self._buf[3] + 4
        packet, self._buf[:] = bytes(self._buf[:n]), self._buf[n:]
        return packet

    def _handle(self, packet: bytes) -> None:
        dxl_id, instruction, params = packet[2], packet[4], packet[5:-1]
        servo = self.servos.get(dxl_id)
        if servo is None:
            return  # nobody on the bus answers: the SDK times out
        if packet[-1] != checksum(packet[2:-1]):
            self.bad_checksums += 1
            self._reply(dxl_id, ERR_CHECKSUM)
            return
        self.packets.append(packet)
        servo.advance(time.monotonic())
        if instruction == PING:
            self._reply(dxl_id, 0)
        elif instruction == READ:
            address, length = params
            self._reply(dxl_id, 0, bytes(servo.table[address : address + length]))
        elif instruction == WRITE:
            self._reply(dxl_id, self._write(servo, params[0], params[1:]))
        else:
            self._reply(dxl_id, ERR_INSTRUCTION)

    @staticmethod
    def _write(servo: Servo, address: int, data: bytes) -> int:
        if address == ADDR_GOAL_POSITION:
            goal = data[0] | data[1] << 8
            if not servo.get(6) <= goal <= servo.get(8):
                return ERR_ANGLE  # outside the angle limits: not applied
        servo.table[address : address + len(data)] = data
        return 0

    def _reply(self, dxl_id: int, error: int, params: bytes = b"") -> None:
        if self.mute:
            self.mute -= 1
            return
        body = bytes((dxl_id, len(params) + 2, error)) + params
        status = b"\xff\xff" + body + bytes((checksum(body),))
        if self.corrupt:
            self.corrupt -= 1
            status = status[:-1] + bytes((status[-1] ^ 0x5A,))
        os.write(self.master, status)


@pytest.fixture
def emulator(monkeypatch: pytest.MonkeyPatch) -> Iterator[MX64Emulator]:
    # The SDK waits 2 x LATENCY_TIMER (16 ms, a USB adapter's latency) + 2 ms for a status
    # packet; the emulator is a Python thread behind a pty, and on a loaded 2-core host it
    # missed that twice in CI. 100 ms (~200 ms per status) is the fix for every test here.
    monkeypatch.setattr(port_handler, "LATENCY_TIMER", 100)
    emu = MX64Emulator(ids=(21, 27, 29))
    yield emu
    emu.close()


@pytest.fixture
def bus(emulator: MX64Emulator) -> Iterator[DynamixelBus]:
    b = DynamixelBus(emulator.path, 1_000_000, retries=0)
    b.open()
    yield b
    b.close()


def test_checksum_and_status_packet_bytes():
    # Protocol 1.0 manual example: ping of id 1 → FF FF 01 02 01 FB.
    assert checksum(bytes((0x01, 0x02, 0x01))) == 0xFB


def test_ping_read_write_through_the_sdk(emulator, bus):
    assert bus.ping(21) == 310
    bus.write2(21, ADDR_MOVING_SPEED, 100)
    assert bus.read2(21, ADDR_MOVING_SPEED) == 100
    assert emulator.servos[21].get(ADDR_MOVING_SPEED) == 100
    # What the SDK put on the wire: FF FF id len=5 WRITE addr lo hi checksum.
    write = next(p for p in emulator.packets if p[4] == WRITE)
    assert write[:7] == bytes((0xFF, 0xFF, 21, 5, WRITE, ADDR_MOVING_SPEED, 100))
    assert write[-1] == checksum(write[2:-1])
    assert emulator.bad_checksums == 0


def test_the_sdk_classifies_the_emulated_faults(emulator):
    port = sdk.PortHandler(emulator.path)
    assert port.openPort() and port.setBaudRate(1_000_000)
    packet = sdk.PacketHandler(1.0)
    try:
        assert packet.read2ByteTxRx(port, 21, ADDR_PRESENT_POSITION) == (2048, sdk.COMM_SUCCESS, 0)
        emulator.corrupt = 1
        assert packet.read2ByteTxRx(port, 21, ADDR_PRESENT_POSITION)[1] == sdk.COMM_RX_CORRUPT
        emulator.mute = 1
        assert packet.read2ByteTxRx(port, 21, ADDR_PRESENT_POSITION)[1] == sdk.COMM_RX_TIMEOUT
        # An instruction with a wrong checksum: the servo answers with the checksum error bit.
        port.writePort(bytes((0xFF, 0xFF, 21, 2, PING, 0x00)))
        port.setPacketTimeout(6)
        status, result = packet.rxPacket(port)
        assert result == sdk.COMM_SUCCESS and status[4] == ERR_CHECKSUM
        assert emulator.bad_checksums == 1
    finally:
        port.closePort()


def test_goal_moves_present_position_at_the_moving_speed(emulator, bus):
    bus.write1(21, ADDR_TORQUE_ENABLE, 1)
    bus.write2(21, ADDR_MOVING_SPEED, speed_units(40.0))  # 40 °/s
    goal = servo_to_ticks(20.0)
    bus.write2(21, ADDR_GOAL_POSITION, goal)
    t0 = time.monotonic()
    time.sleep(0.25)
    moved = ticks_to_servo(bus.read2(21, ADDR_PRESENT_POSITION))
    elapsed = time.monotonic() - t0
    assert 0.0 < moved < 20.0  # on its way, not teleported
    assert moved == pytest.approx(40.0 * elapsed, abs=3.0)
    time.sleep(0.5)
    assert bus.read2(21, ADDR_PRESENT_POSITION) == goal


def test_torque_off_servo_does_not_move(emulator, bus):
    bus.write2(21, ADDR_GOAL_POSITION, servo_to_ticks(30.0))
    time.sleep(0.1)
    assert bus.read2(21, ADDR_PRESENT_POSITION) == 2048


def test_corrupted_status_packet_is_a_clear_error(emulator, bus):
    emulator.corrupt = 1
    with pytest.raises(RobotError, match=r"servo 21: .*Incorrect status packet.*read address 36"):
        bus.read2(21, ADDR_PRESENT_POSITION)


def test_missing_status_packet_is_a_clear_error(emulator, bus):
    emulator.mute = 1
    with pytest.raises(RobotError, match=r"servo 21: .*no status packet.*1 tries"):
        bus.read2(21, ADDR_PRESENT_POSITION)


def test_absent_servo_id_times_out_with_the_id_named(emulator, bus):
    with pytest.raises(RobotError, match=r"servo 5: .*no status packet.*ping"):
        bus.ping(5)


def test_one_bad_status_is_retried_but_not_forever(emulator):
    bus = DynamixelBus(emulator.path, 1_000_000, retries=2)
    bus.open()
    try:
        emulator.corrupt, emulator.mute = 1, 1
        assert bus.read2(21, ADDR_PRESENT_POSITION) == 2048  # third try answers
        emulator.mute = 3
        with pytest.raises(RobotError, match="after 3 tries"):
            bus.read2(21, ADDR_PRESENT_POSITION)
    finally:
        bus.close()


def test_servo_error_bits_are_reported(emulator, bus):
    emulator.servos[21].put(8, 3000)  # CCW angle limit
    with pytest.raises(RobotError, match=r"servo 21 reports .*Angle limit error"):
        bus.write2(21, ADDR_GOAL_POSITION, 3500)


def test_missing_port_is_a_clear_error():
    bus = DynamixelBus("/dev/does-not-exist", 1_000_000, retries=0)
    with pytest.raises(RobotError, match="cannot open the Dynamixel port /dev/does-not-exist"):
        bus.open()


class _StillCamera:
    def open(self) -> None:
        pass

    def read(self) -> np.ndarray:
        return np.zeros((16, 32, 3), np.uint8)

    def close(self) -> None:
        pass


def _robot(emulator: MX64Emulator, **safety) -> DynamixelRobot:
    cfg = RobotConfig.model_validate(
        {
            "shoulder": {"id": 21, "offset_deg": 5.0, "direction": -1},
            "dynamixel": {"port": emulator.path, "retries": 1},
            "cycle": {"hand_time_s": 0.0},
            "safety": {"move_margin_s": 1.0, **safety},
        }
    )
    return DynamixelRobot(cfg, _StillCamera())


def test_robot_moves_the_shoulder_at_the_capped_speed(emulator):
    robot = _robot(emulator)
    robot.connect()
    try:
        assert all(s.table[ADDR_TORQUE_ENABLE] == 1 for s in emulator.servos.values())
        assert emulator.servos[27].get(ADDR_TORQUE_LIMIT) == round(0.4 * 1023)  # fingers capped
        start = robot.shoulder_deg()
        assert start == pytest.approx(-5.0)  # joint = direction · servo − offset at tick 2048
        t0 = time.monotonic()
        robot.move_shoulder(5.0, 40.0)  # 10° at 40 °/s: about 0.25 s
        elapsed = time.monotonic() - t0
        assert robot.shoulder_deg() == pytest.approx(5.0, abs=0.5)
        assert 0.2 < elapsed < 1.0
        # joint 5° → servo (5 + 5)·(−1) = −10° → tick 2048 − 114
        assert emulator.servos[21].get(ADDR_GOAL_POSITION) == servo_to_ticks(-10.0) == 1934
        robot.close_hand()
        assert emulator.servos[29].get(ADDR_GOAL_POSITION) == servo_to_ticks(100.0)
        robot.open_hand()
        assert emulator.servos[27].get(ADDR_GOAL_POSITION) == servo_to_ticks(-160.0)
        robot.release()
        assert all(s.table[ADDR_TORQUE_ENABLE] == 0 for s in emulator.servos.values())
    finally:
        robot.disconnect()


def test_a_blocked_shoulder_times_out_with_a_clear_error(emulator):
    robot = _robot(emulator, move_margin_s=0.2)
    robot.connect()
    try:
        emulator.servos[21].table[ADDR_TORQUE_ENABLE] = 0  # as if the servo shut down
        with pytest.raises(RobotError, match=r"did not reach 15.0° within"):
            robot.move_shoulder(15.0, 40.0)
    finally:
        robot.disconnect()


def test_speed_units_never_zero_and_capped():
    assert speed_units(0.0) == 1  # 0 would be the servo's uncontrolled maximum
    assert speed_units(0.684 * 50) == 50
    assert speed_units(1e6) == 1023
