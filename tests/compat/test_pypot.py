"""pypot (a Dynamixel client that is not the ROBOTIS SDK) scans, reads and moves the virtual bus.

Run by `.ci/run` after `pip install --no-deps pypot==5.0.2` (pypot.dynamixel needs only numpy and
pyserial; its other dependencies, OpenCV among them, are for parts of pypot not used here). Not
collected by the README's `pytest -q` (tests/compat is outside testpaths' recursion).

pypot flushes the port's input and output before every packet it sends. On a pseudo-terminal an
output flush (TCOFLUSH) discards the bytes the kernel has not yet handed to the reading side, so a
write-only packet (a SYNC_WRITE, no reply) followed at once by the next packet can vanish when the
machine is loaded; on a real adapter the bytes have left by then. The test waits ``SETTLE_S``
after each write-only call so what it checks is the protocol, not that pty artefact.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

dynamixel = pytest.importorskip("pypot.dynamixel")

SETTLE_S = 0.02
XL320_IDS, AX12_IDS = list(range(1, 9)), [10]  # robots/quadruped.yaml
GOAL_XL, GOAL_AX = 30, 30  # Goal Position: XL-320 address 30, AX-12A address 30 (2 bytes each)
PRESENT_XL, PRESENT_AX = 37, 36
TORQUE_XL, TORQUE_AX = 24, 24


@pytest.fixture()
def port():
    proc = subprocess.Popen([sys.executable, "-m", "gaitrun", "virtual-bus", "quadruped"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("port: "), proc.stderr.read()
        yield line.split("port: ", 1)[1].strip()
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


def sdk_read(port: str, protocol: float, servo_id: int, address: int, size: int) -> int:
    """The truth, read with the unmodified ROBOTIS SDK."""
    ph = PortHandler(port)
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    try:
        pk = PacketHandler(protocol)
        read = pk.read2ByteTxRx if size == 2 else pk.read1ByteTxRx
        value, result, _ = read(ph, servo_id, address)
        assert result == COMM_SUCCESS
        return value
    finally:
        ph.closePort()


def pypot_degrees(ticks: int) -> float:
    """pypot's conversion for 1024-step servos (pypot/dynamixel/conversion.py dxl_to_degree)."""
    return round(300.0 * ticks / 1023 - 150.0, 2)


def test_dxl320io_scans_reads_and_moves_the_xl320s(port):
    with dynamixel.Dxl320IO(port, baudrate=1_000_000, timeout=0.05) as io:
        assert io.scan(range(20)) == XL320_IDS
        assert io.get_model(XL320_IDS) == ("XL-320",) * 8
        present = io.get_present_position(XL320_IDS)
    ticks = [sdk_read(port, 2.0, i, PRESENT_XL, 2) for i in XL320_IDS]
    assert list(present) == [pypot_degrees(t) for t in ticks]
    with dynamixel.Dxl320IO(port, baudrate=1_000_000, timeout=0.05) as io:
        io.enable_torque([1])
        time.sleep(SETTLE_S)
        io.set_goal_position({1: 20.0})
        time.sleep(SETTLE_S)
        assert io.is_torque_enabled([1]) == (True,)
        deadline = time.monotonic() + 3.0
        while abs(io.get_present_position([1])[0] - 20.0) > 0.5 and time.monotonic() < deadline:
            time.sleep(0.05)
        reached = io.get_present_position([1])[0]
        io.disable_torque(XL320_IDS)
        time.sleep(SETTLE_S)
    assert sdk_read(port, 2.0, 1, GOAL_XL, 2) == 580  # round(1023 * (150 + 20) / 300)
    assert abs(reached - 20.0) <= 0.5
    assert [sdk_read(port, 2.0, i, TORQUE_XL, 1) for i in XL320_IDS] == [0] * 8


def test_dxlio_scans_reads_and_moves_the_ax12a(port):
    with dynamixel.DxlIO(port, baudrate=1_000_000, timeout=0.05) as io:
        assert io.scan(range(20)) == AX12_IDS
        assert io.get_model(AX12_IDS) == ("AX-12",)
        assert io.get_present_voltage(AX12_IDS)[0] > 9.0
        before = io.get_present_position(AX12_IDS)[0]
        assert before == pypot_degrees(sdk_read(port, 1.0, 10, PRESENT_AX, 2))
        io.enable_torque(AX12_IDS)
        time.sleep(SETTLE_S)
        io.set_goal_position({10: -15.0})
        time.sleep(SETTLE_S)
        deadline = time.monotonic() + 3.0
        while abs(io.get_present_position(AX12_IDS)[0] + 15.0) > 0.5 and time.monotonic() < deadline:
            time.sleep(0.05)
        reached = io.get_present_position(AX12_IDS)[0]
        io.disable_torque(AX12_IDS)
        time.sleep(SETTLE_S)
    assert sdk_read(port, 1.0, 10, GOAL_AX, 2) == 460  # round(1023 * (150 - 15) / 300)
    assert abs(reached + 15.0) <= 0.5
    assert sdk_read(port, 1.0, 10, TORQUE_AX, 1) == 0
