"""The virtual bus through the unmodified SDK: both protocols on one pty, memory images,
motion, Status Return Level, broadcast rules, instruction errors and every fault kind."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import termios
import time
from functools import partial

import pytest
import serial
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)
from raw_sdk import PatientPort, before_a_timed_fault, until_the_fault

from gaitrun.driver import protocol as wire
from gaitrun.driver.models import AX_12A, XL_320
from gaitrun.driver.virtual import FaultConfigError, Faults, SimServo, Trigger, VirtualBus
from gaitrun.driver.virtual.chain import ServoChain
from gaitrun.errors import GaitrunError

MIXED = [(1, "XL-320"), (2, "XL-320"), (3, "XL-320"), (7, "AX-12A"), (8, "AX-12A")]
P1, P2 = PacketHandler(1.0), PacketHandler(2.0)


def open_sdk(vb: VirtualBus) -> PortHandler:
    port = PatientPort(vb.port)
    assert port.openPort() and port.setBaudRate(1_000_000)
    return port


@pytest.fixture
def mixed():
    with VirtualBus(MIXED) as vb:
        port = open_sdk(vb)
        yield vb, port
        port.closePort()


# ---- basic access on both protocols, one port ------------------------------------------
def test_ping_read_write_both_protocols_on_one_port(mixed):
    vb, port = mixed
    assert P2.ping(port, 1)[:2] == (350, COMM_SUCCESS)
    assert P1.ping(port, 7)[:2] == (12, COMM_SUCCESS)  # SDK 1.0 ping = PING + READ(0, 2)
    assert P2.ping(port, 7)[1] == COMM_RX_TIMEOUT  # an AX-12A does not speak 2.0
    assert P1.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert P2.read1ByteTxRx(port, 2, 5) == (250, COMM_SUCCESS, 0)  # factory Return Delay Time
    assert P1.read2ByteTxRx(port, 8, 8) == (1023, COMM_SUCCESS, 0)  # CCW angle limit default
    assert P2.write2ByteTxRx(port, 3, 32, 300) == (COMM_SUCCESS, 0)
    assert P1.write2ByteTxRx(port, 7, 32, 200) == (COMM_SUCCESS, 0)
    assert vb.servo(3).read("moving_speed") == 300 and vb.servo(7).read("moving_speed") == 200
    assert vb.servo(3).peek(32, 2) == bytes([300 & 0xFF, 300 >> 8])  # little-endian at XL-320 addr 32


def test_memory_image_has_the_model_defaults():
    xl, ax = SimServo(4, "XL-320"), SimServo(9, "AX-12A")
    for servo, model in ((xl, XL_320), (ax, AX_12A)):
        for address, (size, value) in model.defaults.items():
            if address != model.item("id").address:
                assert int.from_bytes(servo.peek(address, size), "little") == value, (model.name, address)
    assert xl.read("id") == 4 and ax.read("id") == 9
    assert xl.read("present_voltage") == 74 and ax.read("present_voltage") == 111


def test_sync_write_lands_in_every_servo_on_both_protocols(mixed):
    vb, port = mixed
    for ph, ids in ((P2, (1, 2, 3)), (P1, (7, 8))):
        writer = GroupSyncWrite(port, ph, 30, 2)
        for i in ids:
            assert writer.addParam(i, [(100 * i) & 0xFF, (100 * i) >> 8])
        assert writer.txPacket() == COMM_SUCCESS
    assert P2.ping(port, 1)[1] == COMM_SUCCESS  # a round trip: the sync writes were processed
    assert [vb.servo(i).goal_position for i in (1, 2, 3, 7, 8)] == [100, 200, 300, 700, 800]


def test_sync_read_protocol2(mixed):
    vb, port = mixed
    for i, tick in ((1, 11), (2, 222), (3, 1000)):
        vb.servo(i).write("cw_angle_limit", tick)
    reader = GroupSyncRead(port, P2, 6, 4)  # CW and CCW angle limits
    for i in (3, 1, 2):
        reader.addParam(i)
    assert reader.txRxPacket() == COMM_SUCCESS
    assert [reader.getData(i, 6, 2) for i in (1, 2, 3)] == [11, 222, 1000]
    assert [reader.getData(i, 8, 2) for i in (1, 2, 3)] == [1023] * 3
    assert GroupSyncRead(port, P1, 36, 2).txRxPacket() != COMM_SUCCESS  # not on 1.0 (SDK: -9000)


def test_broadcast_ping_answers_in_id_order(mixed):
    vb, port = mixed
    found, result = P2.broadcastPing(port)
    assert result == COMM_SUCCESS
    assert found == {1: [350, 29], 2: [350, 29], 3: [350, 29]}


# ---- motion ------------------------------------------------------------------------------
def test_present_position_moves_toward_goal_at_moving_speed():
    servo = SimServo(1, "XL-320", position=512)
    t0 = servo._t0
    servo.execute(0x03, bytes([24, 0, 1]), t0)  # torque on
    servo.execute(0x03, bytes([32, 0]) + (100).to_bytes(2, "little"), t0)  # 100 units = 11.1 rpm
    servo.execute(0x03, bytes([30, 0]) + (812).to_bytes(2, "little"), t0)  # goal +300 ticks
    ticks_per_s = 100 * 0.111 * 6 / (300 / 1024)  # rpm -> deg/s -> ticks/s = 227.3
    for dt in (0.0, 0.5, 1.0):
        _, data = servo.read_block(37, 2, t0 + dt)
        assert int.from_bytes(data, "little") == round(512 + ticks_per_s * dt)
        assert servo.read_block(49, 1, t0 + dt)[1] == b"\x01"  # Moving
    assert servo.read_block(37, 2, t0 + 2.0)[1] == (812).to_bytes(2, "little")
    assert servo.read_block(49, 1, t0 + 2.0)[1] == b"\x00"


def test_moving_speed_zero_is_the_no_load_maximum_and_torque_off_stays_put():
    servo = SimServo(1, "AX-12A", position=512)
    t0 = servo._t0
    servo.execute(0x03, bytes([30]) + (612).to_bytes(2, "little"), t0)  # torque off: no motion
    assert servo.read_block(36, 2, t0 + 1.0)[1] == (512).to_bytes(2, "little")
    servo.execute(0x03, bytes([24, 1]), t0 + 1.0)
    max_ticks_per_s = 59.0 * 6 / (300 / 1024)
    pos = int.from_bytes(servo.read_block(36, 2, t0 + 1.05)[1], "little")
    assert pos == round(512 + max_ticks_per_s * 0.05)


def test_goal_beyond_angle_limits_is_clamped_and_flagged_on_protocol1():
    servo = SimServo(7, "AX-12A", position=512)
    t0 = servo._t0
    servo.execute(0x03, bytes([6]) + (400).to_bytes(2, "little") + (600).to_bytes(2, "little"), t0)
    servo.execute(0x03, bytes([24, 1]), t0)
    status = wire.parse(servo.execute(0x03, bytes([30]) + (900).to_bytes(2, "little"), t0), status=True)
    assert status.code == 0x02  # angle limit error bit
    assert servo.read_block(36, 2, t0 + 5)[1] == (600).to_bytes(2, "little")


def test_motion_visible_through_the_sdk(mixed):
    vb, port = mixed
    P2.write1ByteTxRx(port, 1, 24, 1)
    P2.write2ByteTxRx(port, 1, 32, 50)  # slow: 5.55 rpm ~ 114 ticks/s
    P2.write2ByteTxRx(port, 1, 30, 900)
    seen = []
    for _ in range(3):
        time.sleep(0.05)
        seen.append(P2.read2ByteTxRx(port, 1, 37)[0])
    assert 512 < seen[0] < seen[1] < seen[2] < 900


# ---- status return level -----------------------------------------------------------------
@pytest.mark.parametrize("level, ping, read, write", [(0, True, False, False), (1, True, True, False),
                                                      (2, True, True, True)])
def test_status_return_level(mixed, level, ping, read, write):
    vb, port = mixed
    for ph, servo_id in ((P2, 2), (P1, 8)):
        vb.servo(servo_id).write("status_return_level", level)
        assert (ph.ping(port, servo_id)[1] == COMM_SUCCESS) == (ping and (ph is P2 or read))  # 1.0 ping reads too
        result = ph.read1ByteTxRx(port, servo_id, 3)[1]
        assert (result == COMM_SUCCESS) == read
        result = ph.write1ByteTxRx(port, servo_id, 25, 1)[0]
        assert (result == COMM_SUCCESS) == write
        assert vb.servo(servo_id).read("led") == 1  # the write landed even when not acknowledged
        vb.servo(servo_id).write("led", 0)


def test_broadcast_write_is_obeyed_silently(mixed):
    vb, port = mixed
    assert P2.write1ByteTxRx(port, 0xFE, 25, 5)[0] == COMM_SUCCESS  # SDK does not wait on broadcast
    assert P1.write1ByteTxRx(port, 0xFE, 25, 1)[0] == COMM_SUCCESS
    assert P2.ping(port, 1)[1] == COMM_SUCCESS
    assert [vb.servo(i).read("led") for i in (1, 2, 3, 7, 8)] == [5, 5, 5, 1, 1]
    assert vb.stats["replies"] == 1  # only the ping answered


# ---- errors the firmware reports -------------------------------------------------------------
def test_protocol2_write_with_ff_ff_fd_in_its_data(mixed):
    """The SDK sends FF FF FD unstuffed; the emulator must still frame it, check the CRC and
    answer it (here with Data Range: 0xFFFF is no goal position), not lose sync."""
    vb, port = mixed
    result, error = P2.writeTxRx(port, 1, 30, 4, [0xFF, 0xFF, 0xFD, 0x00])
    assert (result, error) == (COMM_SUCCESS, wire.ERR_DATA_RANGE)
    assert vb.servo(1).goal_position == 512 and vb.stats["bad_packets"] == 0
    assert P2.write2ByteTxRx(port, 1, 30, 700) == (COMM_SUCCESS, 0)  # next packet fine
    assert vb.servo(1).goal_position == 700


def test_replies_containing_ff_ff_fd_are_stuffed(mixed):
    vb, port = mixed
    vb.servo(2).poke(41, bytes([0xFF, 0xFF, 0xFD, 0x07]))  # present load, then reserved bytes
    data, result, error = P2.readTxRx(port, 2, 41, 4)
    assert (result, error, bytes(data)) == (COMM_SUCCESS, 0, bytes([0xFF, 0xFF, 0xFD, 0x07]))


def test_range_access_and_eeprom_errors(mixed):
    vb, port = mixed
    assert P2.write2ByteTxRx(port, 1, 30, 2000)[1] == wire.ERR_DATA_RANGE
    assert P2.write2ByteTxRx(port, 1, 37, 100)[1] == wire.ERR_ACCESS  # present position is read-only
    assert P2.readTxRx(port, 1, 50, 10)[2] == wire.ERR_ACCESS  # beyond the control table
    P2.write1ByteTxRx(port, 1, 24, 1)
    assert P2.write1ByteTxRx(port, 1, 5, 0)[1] == wire.ERR_ACCESS  # XL-320 EEPROM needs torque off
    assert P1.write2ByteTxRx(port, 7, 30, 2000)[1] == 0x08  # 1.0 range error bit
    assert vb.servo(1).goal_position == 512 and vb.servo(7).goal_position == 512


def test_instruction_errors_for_what_a_model_lacks(mixed):
    vb, port = mixed
    with serial.Serial(vb.port, 1_000_000, timeout=0.5) as raw:
        framer = wire.Framer(status=True)
        raw.write(wire.instruction1(7, 0x08))  # REBOOT: not an AX-12A instruction
        assert [(s.id, s.code) for s in _read_packets(raw, framer, 1)] == [(7, 0x40)]
        bad = bytearray(wire.instruction2(2, 0x03, bytes([25, 0, 1])))
        bad[-2] ^= 0x55
        raw.write(bytes(bad))  # CRC error is answered as such
        assert [(s.id, s.code) for s in _read_packets(raw, framer, 1)] == [(2, wire.ERR_CRC)]
        assert vb.servo(2).read("led") == 0


def _read_packets(raw: serial.Serial, framer: wire.Framer, n: int) -> list:
    out, deadline = [], time.monotonic() + 2
    while len(out) < n and time.monotonic() < deadline:
        out += list(framer.feed(raw.read(raw.in_waiting or 1)))
    return out


def test_reg_write_then_broadcast_action(mixed):
    vb, port = mixed
    assert P2.regWriteTxRx(port, 1, 25, 1, [3]) == (COMM_SUCCESS, 0)
    assert P1.regWriteTxRx(port, 7, 25, 1, [1]) == (COMM_SUCCESS, 0)
    assert vb.servo(1).read("registered") == 1 and vb.servo(1).read("led") == 0
    P2.action(port, 0xFE)
    P1.action(port, 0xFE)
    assert P2.ping(port, 1)[1] == COMM_SUCCESS
    assert (vb.servo(1).read("led"), vb.servo(7).read("led"), vb.servo(1).read("registered")) == (3, 1, 0)


def test_reboot_and_id_change(mixed):
    vb, port = mixed
    assert P2.write1ByteTxRx(port, 3, 3, 33) == (COMM_SUCCESS, 0)  # ID 3 -> 33, answered as ID 3
    assert P2.ping(port, 33)[1] == COMM_SUCCESS and P2.ping(port, 3)[1] == COMM_RX_TIMEOUT
    vb.inject_hardware_error(33, "overload")
    assert P2.reboot(port, 33) == (COMM_SUCCESS, wire.ALERT2)  # answered before it reboots
    assert P2.read1ByteTxRx(port, 33, 50) == (0, COMM_SUCCESS, 0)  # fault cleared, ID kept


# ---- faults ------------------------------------------------------------------------------
def test_silent_servo_never_answers_but_obeys_broadcasts():
    with VirtualBus(MIXED, Faults(silent_ids={2, 7})) as vb:
        port = open_sdk(vb)
        assert P2.ping(port, 2)[1] == COMM_RX_TIMEOUT and P1.ping(port, 7)[1] == COMM_RX_TIMEOUT
        assert P2.ping(port, 1)[1] == COMM_SUCCESS
        writer = GroupSyncWrite(port, P2, 30, 2)
        writer.addParam(2, [0, 3])
        writer.txPacket()
        assert P2.ping(port, 1)[1] == COMM_SUCCESS
        assert vb.servo(2).goal_position == 768
        port.closePort()


def test_dropped_and_corrupted_replies_are_seeded():
    def results(faults):
        with VirtualBus(MIXED, faults) as vb:
            port = open_sdk(vb)
            out = [P2.read1ByteTxRx(port, 1, 3)[1] for _ in range(12)]
            port.closePort()
            return out, vb.stats

    drops, stats = results(Faults(drop_rate=0.5, seed=4))
    assert set(drops) == {COMM_SUCCESS, COMM_RX_TIMEOUT} and stats["dropped"] == drops.count(COMM_RX_TIMEOUT)
    assert results(Faults(drop_rate=0.5, seed=4))[0] == drops  # reproducible
    corrupt, stats = results(Faults(corrupt_rate=1.0))
    assert set(corrupt) == {COMM_RX_CORRUPT} and stats["corrupted"] == 12


@pytest.mark.parametrize("kind, model, servo_id, check", [
    ("overload", "XL-320", 1, lambda vb, port: P2.read1ByteTxRx(port, 1, 50) == (0b001, COMM_SUCCESS, 0x80)),
    ("overheating", "XL-320", 1, lambda vb, port: P2.read1ByteTxRx(port, 1, 50) == (0b010, COMM_SUCCESS, 0x80)),
    ("input_voltage", "XL-320", 1, lambda vb, port: P2.read1ByteTxRx(port, 1, 50) == (0b100, COMM_SUCCESS, 0x80)),
    ("overload", "AX-12A", 7, lambda vb, port: P1.read1ByteTxRx(port, 7, 3) == (7, COMM_SUCCESS, 0x20)),
    ("overheating", "AX-12A", 7, lambda vb, port: P1.read1ByteTxRx(port, 7, 43) == (75, COMM_SUCCESS, 0x04)),
    ("input_voltage", "AX-12A", 7, lambda vb, port: P1.read1ByteTxRx(port, 7, 42) == (55, COMM_SUCCESS, 0x01)),
])
def test_hardware_error_after_a_given_time(kind, model, servo_id, check):
    """A fault timed in seconds (wall clock: what this test is about) comes with the first packet
    after its time; the read before it is healthy."""
    when = 0.3
    ph = P1 if model == "AX-12A" else P2

    def healthy(vb, port):
        ph.write1ByteTxRx(port, servo_id, 24, 1)
        return ph.read1ByteTxRx(port, servo_id, 24)

    bus = partial(VirtualBus, MIXED, Faults(hardware_error=(servo_id, kind, when)))
    with before_a_timed_fault(bus, when, healthy) as (vb, port, before):
        assert before == (1, COMM_SUCCESS, 0)  # healthy before
        until_the_fault(vb, when)
        assert check(vb, port)
        shuts_down = kind != "input_voltage"  # default Shutdown masks: overload + overheating
        assert vb.servo(servo_id).output_enabled is not shuts_down


PORT_GONE = (serial.SerialException, OSError, termios.error)


def test_unplugged_adapter_makes_the_sdk_raise():
    with VirtualBus(MIXED, Faults(unplug_after="packets:2")) as vb:  # once the second packet is in
        port = open_sdk(vb)
        assert P2.ping(port, 1)[1] == COMM_SUCCESS
        writer = GroupSyncWrite(port, P2, 30, 2)
        writer.addParam(1, [0, 2])
        writer.txPacket()  # the second packet: no reply is due, the adapter goes
        assert vb.unplugged.wait(10)
        with pytest.raises(PORT_GONE):
            P2.ping(port, 1)
    with VirtualBus(MIXED) as vb:
        port = open_sdk(vb)
        vb.unplug()  # at runtime
        writer = GroupSyncWrite(port, P2, 30, 2)
        writer.addParam(1, [0, 2])
        with pytest.raises(PORT_GONE):
            writer.txPacket()


def test_fault_configuration_is_checked():
    with pytest.raises(FaultConfigError, match="between 0 and 1"):
        Faults(drop_rate=1.5)
    with pytest.raises(FaultConfigError, match="unknown hardware error"):
        Faults(hardware_error=(1, "melting", 0))
    assert Faults.parse_hardware_error("3:overheat:2.5") == (3, "overheating", Trigger("seconds", 2.5))
    assert Faults(hardware_errors=[(3, "voltage", 1)]).hardware_errors == ((3, "input_voltage", Trigger("seconds", 1)),)


def test_fault_triggers_share_one_grammar():
    """The WHEN of --hardware-error, --lose and --unplug-after: seconds (wall clock) or an event."""
    assert Faults.parse_hardware_error("10:overheating:torque-on+50") == (10, "overheating", Trigger("torque-on", 50))
    assert Faults.parse_hardware_error("10:overload") == (10, "overload", Trigger("seconds", 0))
    assert Faults.parse_lost("7:goals:120") == (7, Trigger("goals", 120))
    assert Faults.parse_lost("7:2.5s") == (7, Trigger("seconds", 2.5))
    assert Faults.parse_unplug("torque-on") == Trigger("torque-on", 0)
    assert Faults.parse_unplug("packets:40") == Trigger("packets", 40)
    assert Faults(unplug_after="torque-on+5", lost=((7, 3),)).unplug_after == Trigger("torque-on", 5)
    assert list(Faults(unplug_after="torque-on+5", lost=((7, 3),)).describe()) == [
        "unplug 5 goal positions after torque-on", "servo 7 disconnected after 3 s"]
    for bad in ("soon", "torque-on+", "torque-on+x", "goals:0", "packets:-3", "goals:1.5", "-1", "torque-off"):
        with pytest.raises(FaultConfigError, match=f"--lose 7:{re.escape(bad)}: "):
            Faults.parse_lost(f"7:{bad}")


def test_duplicate_ids_on_one_protocol_are_refused_but_shared_across_protocols_allowed():
    with pytest.raises(ValueError, match="duplicate"):
        ServoChain([SimServo(1, "XL-320"), SimServo(1, "XL-320")])
    chain = ServoChain([SimServo(1, "XL-320"), SimServo(1, "AX-12A")])
    assert len(chain.handle(wire.parse(wire.instruction1(1, 0x01)), 0.0)) == 1


# ---- from robot files ------------------------------------------------------------------------
def test_from_robot_builds_the_quadruped_chain():
    from gaitrun.robots import load_robot

    robot = load_robot("quadruped")
    with VirtualBus.from_robot(robot) as vb:
        assert sorted((s.id, s.model.name) for s in vb.servos) == sorted((j.id, j.model) for j in robot.joints)
        port = open_sdk(vb)
        ax = next(j for j in robot.joints if j.model == "AX-12A")
        assert P1.ping(port, ax.id)[:2] == (12, COMM_SUCCESS)
        port.closePort()


# ---- the command --------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_virtual_bus_command_serves_until_signalled(sig):
    proc = subprocess.Popen([sys.executable, "-m", "gaitrun", "virtual-bus", "quadruped", "--silent", "3"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        line = proc.stdout.readline()
        assert line.startswith("port: /dev/")
        port = PatientPort(line.split(" ", 1)[1].strip())  # the bus is another process: a patient client
        assert port.openPort()
        assert P2.ping(port, 1)[:2] == (350, COMM_SUCCESS)
        assert P2.ping(port, 3)[1] == COMM_RX_TIMEOUT
        port.closePort()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
    finally:
        proc.kill() if proc.poll() is None else None
    assert proc.returncode == 0 and "Traceback" not in err


def test_virtual_bus_command_rejects_bad_faults_in_one_line():
    proc = subprocess.run([sys.executable, "-m", "gaitrun", "virtual-bus", "quadruped", "--hardware-error", "99:overload"],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and "no servo with ID 99" in proc.stderr and "Traceback" not in proc.stderr


def test_a_servo_hears_only_a_port_at_its_baud_rate():
    with VirtualBus(MIXED, baud_rate=57600) as vb:
        assert vb.servo(1).read("baud_rate") == 1 and vb.servo(7).read("baud_rate") == 34  # e-Manual values
        port = open_sdk(vb)  # 1 Mbps
        assert P2.ping(port, 1)[1] == COMM_RX_TIMEOUT and P1.ping(port, 7)[1] == COMM_RX_TIMEOUT
        assert port.setBaudRate(57600)
        assert P2.ping(port, 1)[1] == COMM_SUCCESS and P1.ping(port, 7)[1] == COMM_SUCCESS
        assert P2.write1ByteTxRx(port, 1, 4, 3) == (COMM_SUCCESS, 0)  # XL-320 -> 1 Mbps
        assert P2.ping(port, 1)[1] == COMM_RX_TIMEOUT
        assert port.setBaudRate(1_000_000) and P2.ping(port, 1)[1] == COMM_SUCCESS
    with pytest.raises(GaitrunError, match="cannot run at 500000 bps"):
        VirtualBus(MIXED, baud_rate=500_000)


def test_a_hand_turns_a_servo_only_while_its_torque_is_off(mixed):
    """VirtualBus.turn_by_hand: Present Position as the SDK reads it follows the hand (both
    protocols, the ends of the range stop it); a servo holding torque does not give way."""
    vb, port = mixed
    assert vb.turn_by_hand(0, 30.0) == XL_320.center_tick + 102  # 30 deg = 102.4 ticks of 300/1024
    assert P2.read2ByteTxRx(port, 1, XL_320.item("present_position").address)[0] == XL_320.center_tick + 102
    assert vb.turn_by_hand(3, -400.0) == 0  # the AX-12A (ID 7) stops at tick 0
    assert P1.read2ByteTxRx(port, 7, AX_12A.item("present_position").address)[0] == 0
    held = XL_320.center_tick + 102
    assert P2.write2ByteTxRx(port, 1, XL_320.item("goal_position").address, held)[0] == COMM_SUCCESS
    assert P2.write1ByteTxRx(port, 1, XL_320.item("torque_enable").address, 1)[0] == COMM_SUCCESS  # holds there
    with pytest.raises(GaitrunError, match="torque is on; a hand cannot turn it"):
        vb.turn_by_hand(0, -30.0)
    assert P2.read2ByteTxRx(port, 1, XL_320.item("present_position").address)[0] == XL_320.center_tick + 102


def test_factory_servos_are_plugged_in_the_order_setup_asks_for_them():
    """Set-up leaves the joint whose ID and rate are a new servo's (quadruped: L1.lift, ID 1 at
    1 Mbps) for last; the one-at-a-time virtual bus plugs its servos in that order too."""
    from gaitrun.robots import load_robot

    robot = load_robot("quadruped")
    with VirtualBus.factory(robot, "one") as vb:
        assert vb.servos == (vb.pool[1],)  # L1.shoulder's first
        said = [vb.connect_next() for _ in range(len(vb.pool))]
        assert said[-2] == f"servo 1 of {len(vb.pool)} (XL-320) connected alone" and vb.pool[0] not in said[:-2]
        assert said[-1] == f"all {len(vb.pool)} servos connected"
