"""The conftest's in-process reply timeouts (``_timeouts_on_the_emulators_events``) hold in module
fixtures too: those are set up before any function-scoped fixture, and a dry run in one (test_figures,
test_replay_plot) read the SDK's own wall-clock limit, under load, as four lost readback reads."""

from __future__ import annotations

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from gaitrun.driver.virtual import Faults, VirtualBus

LATE_MS = 200.0  # the reply leaves this late: past the raw SDK's own limit (2 x 16 ms + wire + 2 ms)
SERVO = (1, "XL-320")
PRESENT_POSITION = 37  # XL-320, 2 bytes (e-Manual: XL-320 control table)


def late_read() -> tuple[int, int]:
    with VirtualBus([SERVO], Faults(latency_ms=LATE_MS), baud_rate=1_000_000) as vb:
        port = PortHandler(vb.port)  # the raw SDK's port: its reply limit is ~36 ms
        assert port.openPort() and port.setBaudRate(vb.baud_rate)
        try:
            value, comm, _error = PacketHandler(2.0).read2ByteTxRx(port, SERVO[0], PRESENT_POSITION)
        finally:
            port.closePort()
    return comm, value


@pytest.fixture(scope="module")
def read_in_a_module_fixture() -> tuple[int, int]:
    return late_read()


def test_a_late_reply_is_waited_for_in_a_module_fixture(read_in_a_module_fixture):
    comm, value = read_in_a_module_fixture
    assert comm == COMM_SUCCESS, PacketHandler(2.0).getTxRxResult(comm)
    assert 0 <= value <= 1023


def test_and_in_a_test():
    assert late_read()[0] == COMM_SUCCESS
