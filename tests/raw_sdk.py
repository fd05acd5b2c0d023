"""The unmodified dynamixel-sdk, as tests use it beside gaitrun's Bus: an independent reader of what
the virtual servos hold (Torque Enable read back, packets the emulator answers)."""

from __future__ import annotations

import contextlib
import select
import time

from dynamixel_sdk import PortHandler

LATENCY_MS = 150.0  # a loaded test machine can leave another process's virtual bus unscheduled for 100+ ms
# (in this process the conftest ends a reply wait on the emulator's events instead: a silent servo still
# times out at once there); the gaitrun processes the tests start allow the same (conftest)
POLL_S = 0.0005  # longest wait per empty read; the SDK checks its timeout between reads


class PatientPort(PortHandler):
    """The SDK's PortHandler allowing LATENCY_MS (not 16 ms) of adapter latency per reply, and
    waiting for reply bytes in ``select`` instead of spinning. The SDK polls ``readPort`` in a busy
    loop while it waits: that burns a core a loaded machine does not have and, with the virtual bus
    in the same process, keeps the GIL from the emulator thread that has to answer. Packets, their
    checks and the timeout rule are the SDK's."""

    def setPacketTimeout(self, packet_length):  # noqa: N802 - SDK API
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2 * LATENCY_MS + 2.0

    def readPort(self, length):  # noqa: N802 - SDK API
        data = self.ser.read(length)
        if not data:
            select.select([self.ser.fileno()], [], [], POLL_S)
            data = self.ser.read(length)
        return data


@contextlib.contextmanager
def before_a_timed_fault(make_bus, when_s: float, first, tries: int = 5):
    """A started VirtualBus (``make_bus()``) and a PatientPort on it, with ``first(vb, port)`` (what
    must happen before a fault timed ``when_s`` after the bus's start) served within that time; on
    a machine that starved it past the fault's time the bus is started afresh, since ``first`` then
    says nothing of "before". Yields (vb, port, what ``first`` returned); once the body has waited
    for the fault (:func:`until_the_fault`), what it reads is after it."""
    for _ in range(tries):
        vb = make_bus().start()
        port = PatientPort(vb.port)
        assert port.openPort() and port.setBaudRate(1_000_000)
        try:
            got = first(vb, port)
            if time.monotonic() - vb.started_at < when_s:
                yield vb, port, got
                return
        finally:
            port.closePort()
            vb.stop()
    raise AssertionError(f"{tries} times the reads before a fault timed {when_s} s took longer than that")


def until_the_fault(vb, when_s: float, margin_s: float = 0.02) -> None:
    """Sleep until ``when_s`` (and a margin) after the virtual bus started: a fault timed in
    seconds comes with the first packet after that."""
    time.sleep(max(0.0, vb.started_at + when_s + margin_s - time.monotonic()))
