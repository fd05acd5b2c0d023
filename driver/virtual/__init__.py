"""The virtual bus: simulated servos behind a pty that the unmodified SDK opens by path."""

from driver.virtual.chain import ServoChain
from driver.virtual.faults import FaultConfigError, Faults, fault_kind
from driver.virtual.pty_bus import VirtualBus
from driver.virtual.servo import SimServo

__all__ = ["VirtualBus", "Faults", "FaultConfigError", "SimServo", "ServoChain", "fault_kind"]
