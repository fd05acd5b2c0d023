"""Virtual servos that fail as the real firmware does (e-Manual; docs/hardware.md), seen
through the unmodified SDK: shutdown and recovery per model, Protocol 2.0 length / access /
instruction errors, one REG_WRITE held, instructions a model lacks, the AX-12A's EEPROM Lock,
and faults on the host-to-servo direction."""

from __future__ import annotations

import time

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupSyncWrite, PacketHandler
from test_virtual_bus import MIXED, PORT_GONE, open_sdk

from gaitrun.driver import protocol as wire
from gaitrun.driver.virtual import Faults, VirtualBus

P1, P2 = PacketHandler(1.0), PacketHandler(2.0)
XL, AX = 1, 7  # an XL-320 and an AX-12A of MIXED


@pytest.fixture
def mixed():
    with VirtualBus(MIXED) as vb:
        port = open_sdk(vb)
        yield vb, port
        port.closePort()


def _moves(vb, port, ph, servo_id, address, goal) -> bool:
    """Whether the servo moves toward ``goal`` within 0.1 s (Present Position changes)."""
    before = ph.read2ByteTxRx(port, servo_id, address)[0]
    ph.write2ByteTxRx(port, servo_id, 30, goal)
    time.sleep(0.1)
    return ph.read2ByteTxRx(port, servo_id, address)[0] != before


# ---- shutdown and recovery --------------------------------------------------------------
def test_ax12a_overload_sets_torque_limit_0_and_writing_it_restores_output(mixed):
    vb, port = mixed
    assert P1.write1ByteTxRx(port, AX, 24, 1) == (COMM_SUCCESS, 0)
    vb.inject_hardware_error(AX, "overload")
    assert P1.read2ByteTxRx(port, AX, 34) == (0, COMM_SUCCESS, 0x20)  # Torque Limit 0, overload bit
    assert P1.read1ByteTxRx(port, AX, 24)[0] == 1  # Torque Enable still reads 1 ...
    assert not _moves(vb, port, P1, AX, 36, 700)  # ... but there is no output
    assert P1.write2ByteTxRx(port, AX, 34, 1023) == (COMM_SUCCESS, 0)  # the status after the write
    assert P1.read2ByteTxRx(port, AX, 34) == (1023, COMM_SUCCESS, 0)  # overload gone with the output
    assert _moves(vb, port, P1, AX, 36, 300)


def test_ax12a_persisting_overheat_trips_again_until_it_cools(mixed):
    vb, port = mixed
    P1.write1ByteTxRx(port, AX, 24, 1)
    vb.inject_hardware_error(AX, "overheating")
    P1.write2ByteTxRx(port, AX, 34, 1023)
    assert P1.read2ByteTxRx(port, AX, 34) == (0, COMM_SUCCESS, 0x04)  # still hot: shut down again
    vb.servo(AX).clear_condition("overheating")
    P1.write2ByteTxRx(port, AX, 34, 1023)
    assert P1.read2ByteTxRx(port, AX, 34) == (1023, COMM_SUCCESS, 0)
    assert _moves(vb, port, P1, AX, 36, 700)


def test_xl320_shutdown_turns_torque_off_until_reboot(mixed):
    vb, port = mixed
    P2.write1ByteTxRx(port, XL, 24, 1)
    vb.inject_hardware_error(XL, "overload")
    assert P2.read1ByteTxRx(port, XL, 24) == (0, COMM_SUCCESS, 0x80)  # torque off, alert bit
    vb.servo(XL).clear_condition("overload")
    P2.write1ByteTxRx(port, XL, 24, 1)
    assert P2.read1ByteTxRx(port, XL, 24)[0] == 0  # still held off: Hardware Error Status latched
    assert P2.read1ByteTxRx(port, XL, 50) == (0b001, COMM_SUCCESS, 0x80)
    assert not _moves(vb, port, P2, XL, 37, 700)
    P2.reboot(port, XL)
    assert P2.read1ByteTxRx(port, XL, 50) == (0, COMM_SUCCESS, 0)
    P2.write1ByteTxRx(port, XL, 24, 1)
    assert _moves(vb, port, P2, XL, 37, 300)


def test_xl320_shutdown_by_torque_limit_sets_it_0_and_writing_it_restores_output():
    """``xl320_shutdown='torque-limit'``: the XL-320 as its e-Manual's Shutdown section says (Torque
    Limit(35) becomes 0, Torque Enable untouched); Hardware Error Status shows the condition
    while it is present, with the alert bit, and nothing is latched."""
    with VirtualBus(MIXED, Faults(xl320_shutdown="torque-limit")) as vb:
        port = open_sdk(vb)
        assert P2.write1ByteTxRx(port, XL, 24, 1) == (COMM_SUCCESS, 0)
        vb.inject_hardware_error(XL, "overload")
        assert P2.read2ByteTxRx(port, XL, 35) == (0, COMM_SUCCESS, 0x80)  # Torque Limit 0, alert bit
        assert P2.read1ByteTxRx(port, XL, 24)[0] == 1  # Torque Enable still reads 1 ...
        assert P2.read1ByteTxRx(port, XL, 50) == (0b001, COMM_SUCCESS, 0x80)
        assert not _moves(vb, port, P2, XL, 37, 700)  # ... but there is no output
        assert P2.write2ByteTxRx(port, XL, 35, 1023) == (COMM_SUCCESS, 0)  # the overload went with the output
        assert P2.read2ByteTxRx(port, XL, 35) == (1023, COMM_SUCCESS, 0)
        assert P2.read1ByteTxRx(port, XL, 50) == (0, COMM_SUCCESS, 0)
        assert _moves(vb, port, P2, XL, 37, 300)
        vb.inject_hardware_error(XL, "overheating")  # persists: a Torque Limit write trips again
        P2.write2ByteTxRx(port, XL, 35, 1023)
        assert P2.read2ByteTxRx(port, XL, 35) == (0, COMM_SUCCESS, 0x80)
        vb.servo(XL).clear_condition("overheating")
        assert P2.read1ByteTxRx(port, XL, 50) == (0, COMM_SUCCESS, 0)  # cooled: no condition shown
        assert P2.write2ByteTxRx(port, XL, 35, 1023) == (COMM_SUCCESS, 0)
        assert P2.read2ByteTxRx(port, XL, 35) == (1023, COMM_SUCCESS, 0)
        port.closePort()


@pytest.mark.parametrize("ph, servo_id, limit_address, present", [(P2, XL, 35, 37), (P1, AX, 34, 36)])
def test_torque_limit_0_means_no_motion(mixed, ph, servo_id, limit_address, present):
    vb, port = mixed
    ph.write1ByteTxRx(port, servo_id, 24, 1)
    ph.write2ByteTxRx(port, servo_id, limit_address, 0)
    assert not _moves(vb, port, ph, servo_id, present, 800)
    ph.write2ByteTxRx(port, servo_id, limit_address, 1023)
    assert _moves(vb, port, ph, servo_id, present, 200)


# ---- Protocol 2.0 errors ----------------------------------------------------------------
def test_protocol2_partial_multibyte_write_is_a_data_length_error(mixed):
    vb, port = mixed
    assert P2.write1ByteTxRx(port, XL, 30, 0x20) == (COMM_SUCCESS, wire.ERR_DATA_LENGTH)  # low byte of goal
    assert P2.write1ByteTxRx(port, XL, 31, 0x01) == (COMM_SUCCESS, wire.ERR_DATA_LENGTH)  # high byte
    assert P2.writeTxRx(port, XL, 30, 3, [0, 2, 100]) == (COMM_SUCCESS, wire.ERR_DATA_LENGTH)  # 1.5 items
    assert vb.servo(XL).goal_position == 512 and vb.servo(XL).read("moving_speed") == 0  # nothing merged
    assert P2.writeTxRx(port, XL, 30, 4, [0, 2, 100, 0]) == (COMM_SUCCESS, 0)  # two whole items: fine
    assert (vb.servo(XL).goal_position, vb.servo(XL).read("moving_speed")) == (512, 100)


def test_protocol2_reserved_address_is_an_access_error(mixed):
    vb, port = mixed
    assert P2.write1ByteTxRx(port, XL, 26, 1) == (COMM_SUCCESS, wire.ERR_ACCESS)  # 26 is not an XL-320 item
    assert P2.writeTxRx(port, XL, 24, 3, [1, 1, 0]) == (COMM_SUCCESS, wire.ERR_ACCESS)  # spans 26
    assert not vb.servo(XL).torque_enabled


def test_action_with_nothing_registered_is_an_instruction_error(mixed):
    vb, port = mixed
    # Protocol 2.0: the SDK sends a unicast ACTION without reading its reply; read that status
    # packet straight from the port (a second request would flush it if it had already arrived).
    P2.action(port, XL)
    port.setPacketTimeout(11)  # a status packet without parameters: 11 bytes
    status, result = P2.rxPacket(port, False)
    assert result == COMM_SUCCESS and status[8] == wire.ERR_INSTRUCTION, (status, result)  # byte 8: Error
    # Protocol 1.0: the SDK's ACTION waits for the status itself but returns only the result,
    # so send the same packet through txRxPacket, which also returns the status's error byte
    txpacket = [0] * 6
    txpacket[2], txpacket[3], txpacket[4] = AX, 2, 0x05  # ID, Length, ACTION
    _, result, error = P1.txRxPacket(port, txpacket)
    assert (result, error) == (COMM_SUCCESS, 0x40), (result, error)  # bit 6: Instruction Error


def test_only_one_reg_write_is_held(mixed):
    vb, port = mixed
    assert P2.regWriteTxRx(port, XL, 25, 1, [3]) == (COMM_SUCCESS, 0)  # LED
    assert P2.regWriteTxRx(port, XL, 30, 2, [0, 3]) == (COMM_SUCCESS, 0)  # goal 768 replaces it
    P2.action(port, 0xFE)
    assert P2.ping(port, XL)[1] == COMM_SUCCESS
    assert (vb.servo(XL).read("led"), vb.servo(XL).goal_position) == (0, 768)


# ---- instructions a model lacks -----------------------------------------------------------
def test_xl320_bulk_read_is_not_answered_so_group_bulk_read_fails(mixed):
    vb, port = mixed
    reader = GroupBulkRead(port, P2)
    assert reader.addParam(1, 37, 2) and reader.addParam(2, 37, 2)
    assert reader.txRxPacket() == COMM_RX_TIMEOUT  # not COMM_SUCCESS with garbage
    assert vb.stats["replies"] == 0


def test_protocol1_sync_read_is_not_answered(mixed):
    vb, port = mixed
    P1.txPacket(port, [0xFF, 0xFF, 0xFE, 6, 0x82, 36, 2, 7, 8, 0])  # (checksum filled in by txPacket)
    port.is_using = False  # txPacket alone leaves the SDK's flag set
    time.sleep(0.05)
    assert vb.stats["replies"] == 0
    assert P1.ping(port, AX)[1] == COMM_SUCCESS  # and the bus still works


def test_broadcast_factory_reset_all_is_ignored(mixed):
    vb, port = mixed
    P2.write1ByteTxRx(port, XL, 25, 2)
    P2.write1ByteTxRx(port, XL, 5, 0)  # Return Delay Time (EEPROM) away from its default
    P2.factoryReset(port, 0xFE, 0xFF)
    assert P2.ping(port, XL)[1] == COMM_SUCCESS
    assert vb.servo(XL).read("return_delay_time") == 0 and vb.servo(XL).read("led") == 2
    P2.factoryReset(port, 0xFE, 0x02)  # keep ID and baud: allowed by broadcast
    assert P2.ping(port, XL)[1] == COMM_SUCCESS
    assert vb.servo(XL).read("return_delay_time") == 250


# ---- AX-12A EEPROM lock ------------------------------------------------------------------------
def test_ax12a_lock_holds_eeprom_until_power_off(mixed):
    vb, port = mixed
    assert P1.write1ByteTxRx(port, AX, 5, 0) == (COMM_SUCCESS, 0)
    assert P1.write1ByteTxRx(port, AX, 47, 1) == (COMM_SUCCESS, 0)  # Lock
    assert P1.write1ByteTxRx(port, AX, 5, 100)[1] != 0  # refused
    assert P1.write1ByteTxRx(port, AX, 47, 0)[1] != 0  # cannot unlock
    assert P1.write2ByteTxRx(port, AX, 30, 600) == (COMM_SUCCESS, 0)  # RAM still writable
    assert (vb.servo(AX).read("return_delay_time"), vb.servo(AX).read("lock")) == (0, 1)
    vb.servo(AX).power_cycle()
    assert vb.servo(AX).read("lock") == 0
    assert P1.write1ByteTxRx(port, AX, 5, 100) == (COMM_SUCCESS, 0)
    assert vb.servo(AX).read("return_delay_time") == 100


# ---- host-to-servo faults ---------------------------------------------------------------
def test_dropped_instructions_never_reach_the_servo():
    with VirtualBus(MIXED, Faults(drop_instruction_rate=1.0)) as vb:
        port = open_sdk(vb)
        writer = GroupSyncWrite(port, P2, 30, 2)
        writer.addParam(XL, [0, 3])
        assert writer.txPacket() == COMM_SUCCESS  # the host cannot tell
        assert P2.ping(port, XL)[1] == COMM_RX_TIMEOUT
        assert vb.servo(XL).goal_position == 512
        assert vb.stats["instructions_dropped"] == 2
        port.closePort()


def test_corrupted_instructions_get_a_checksum_error_or_nothing():
    with VirtualBus(MIXED, Faults(corrupt_instruction_rate=1.0)) as vb:
        port = open_sdk(vb)
        assert P2.write1ByteTxRx(port, XL, 25, 1) == (COMM_SUCCESS, wire.ERR_CRC)
        assert P1.write1ByteTxRx(port, AX, 25, 1) == (COMM_SUCCESS, 0x10)
        assert vb.servo(XL).read("led") == 0 and vb.servo(AX).read("led") == 0
        assert vb.stats["instructions_corrupted"] == 2
        port.closePort()


def test_lost_torque_off_sync_writes():
    with VirtualBus(MIXED, Faults(lose_torque_off=1)) as vb:
        port = open_sdk(vb)
        P2.write1ByteTxRx(port, XL, 24, 1)
        for attempt in range(2):
            writer = GroupSyncWrite(port, P2, 24, 1)
            writer.addParam(XL, [0])
            writer.txPacket()
            assert P2.read1ByteTxRx(port, XL, 24)[0] == 1 - attempt  # the first is lost, the second lands
        port.closePort()


def test_lost_servo_goes_deaf_and_mute_once_its_trigger_comes():
    with VirtualBus(MIXED, Faults(lost=((XL, "packets:1"),))) as vb:  # lost once the first packet is answered
        port = open_sdk(vb)
        assert P2.write1ByteTxRx(port, XL, 24, 1) == (COMM_SUCCESS, 0)
        assert P2.ping(port, XL)[1] == COMM_RX_TIMEOUT
        writer = GroupSyncWrite(port, P2, 24, 1)
        writer.addParam(XL, [0])
        writer.txPacket()
        assert P2.ping(port, 2)[1] == COMM_SUCCESS  # the rest of the chain still works
        assert vb.servo(XL).torque_enabled  # it never heard the torque-off


def _sync_goal(port, servo_ids, goal) -> None:
    writer = GroupSyncWrite(port, P2, 30, 2)
    for servo_id in servo_ids:
        writer.addParam(servo_id, [goal & 0xFF, goal >> 8])
    assert writer.txPacket() == COMM_SUCCESS


def test_servo_lost_at_torque_on_plus_n_hears_the_nth_goal_and_nothing_after():
    """``torque-on+3``: counted from the packets the servos receive, not from a clock: the goal
    sent before torque-on does not count, the third goal after it lands, the fourth never does."""
    with VirtualBus(MIXED, Faults(lost=((XL, "torque-on+3"),))) as vb:
        port = open_sdk(vb)
        _sync_goal(port, [XL, 2], 500)  # Goal = Present before torque on, as Bus.torque does
        assert P2.write1ByteTxRx(port, XL, 24, 1) == (COMM_SUCCESS, 0)
        for goal in (510, 520):
            _sync_goal(port, [XL, 2], goal)
        assert P2.read2ByteTxRx(port, XL, 30) == (520, COMM_SUCCESS, 0)  # still connected after two
        _sync_goal(port, [XL, 2], 530)
        _sync_goal(port, [XL, 2], 540)
        assert P2.ping(port, XL)[1] == COMM_RX_TIMEOUT  # gone after the third
        assert P2.read2ByteTxRx(port, 2, 30) == (540, COMM_SUCCESS, 0)  # the rest of the chain heard both
        assert vb.servo(XL).goal_position == 530 and vb.servo(XL).torque_enabled  # it keeps what it had
        port.closePort()


def test_hardware_error_at_goals_n_and_unplug_at_packets_n():
    with VirtualBus(MIXED, Faults(hardware_error=(AX, "overload", "goals:2"), unplug_after="packets:5")) as vb:
        port = open_sdk(vb)
        assert P1.write1ByteTxRx(port, AX, 24, 1) == (COMM_SUCCESS, 0)  # packet 1
        assert P1.write2ByteTxRx(port, AX, 30, 600) == (COMM_SUCCESS, 0)  # 2: goal 1
        assert P1.write2ByteTxRx(port, AX, 30, 610) == (COMM_SUCCESS, 0)  # 3: goal 2, answered before the fault
        assert P1.read2ByteTxRx(port, AX, 34) == (0, COMM_SUCCESS, 0x20)  # 4: shut down (Torque Limit 0)
        assert not vb.unplugged.is_set()
        with pytest.raises(PORT_GONE):  # 5 reaches the servos, then the adapter is gone
            P2.ping(port, XL)
        assert vb.unplugged.wait(5) and vb.chain.events.packets == 5  # set just after the master closes
        port.closePort()


def test_latency_delays_every_reply():
    with VirtualBus(MIXED, Faults(latency_ms=20)) as vb:
        port = open_sdk(vb)
        t = time.monotonic()
        for _ in range(5):
            assert P2.ping(port, XL)[1] == COMM_SUCCESS
        assert time.monotonic() - t >= 5 * 0.020  # a lower bound only (never an upper one)
        port.closePort()
