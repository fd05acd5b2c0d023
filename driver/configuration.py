"""The configure policy: what every servo is set to before streaming, and the EEPROM rules it keeps.

:func:`configure` (``Bus.configure``): Status Return Level 2, a Torque Limit a shutdown left at 0
restored, Return Delay Time 0, joint mode, the robot file's angle limits, Moving Speed. EEPROM
items are written only where the servo holds another value (EEPROM has a limited write life,
and the XL-320 and X series take EEPROM writes only with torque off); a servo found holding
torque keeps it unless its EEPROM must change.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from gaitrun.driver import protocol as wire
from gaitrun.driver.bus_errors import ServoError, ServoHardwareError, ServoTimeout, servo_name
from gaitrun.driver.servos import ServoSpec

if TYPE_CHECKING:
    from gaitrun.driver.bus import Bus


def configure(bus: Bus, moving_speed: int = 0, *,
              before_release: Callable[[list[int]], None] | None = None) -> list[str]:
    """Prepare every servo for streaming: Status Return Level 2, a Torque Limit a shutdown left
    at 0 restored, Return Delay Time 0, joint mode, angle limits from the robot file, Moving
    Speed (0 = maximum). EEPROM items (limits, return delay, mode) are written only where the
    servo holds another value (EEPROM has a limited write life, and the XL-320 and X series
    take EEPROM writes only with torque off). A servo found holding torque (left on by a
    command that was killed) keeps it when nothing in its EEPROM differs, so the robot does
    not sag; where something does, it is released first, after ``before_release(ids)`` was
    told which servos will go limp. Returns what was changed, one line per servo and item
    (for the run log)."""
    changes: list[str] = []
    plans = []
    for spec in bus.specs:
        status_return_level_2(bus, spec)
        changes += restore_torque_limit(bus, spec)  # first: until then an AX-12A flags every reply
        wanted = eeprom_wanted(spec)
        held = bus.read_many(spec.id, tuple(wanted))  # one READ of the block that covers them
        differ = {item: (held[item], value) for item, value in wanted.items() if held[item] != value}
        plans.append((spec, differ, bool(differ) and bus.read_torque([spec.id])[spec.id] != 0))
    releasing = [spec.id for spec, _, release in plans if release]
    if releasing and before_release is not None:
        before_release(releasing)
    for spec, differ, release in plans:
        if release:
            bus.write(spec.id, "torque_enable", 0)
            changes.append(f"{_named(spec)}: torque released to write its EEPROM")
        for item, (now, value) in differ.items():
            bus.write(spec.id, item, value)
            changes.append(f"{_named(spec)}: {item} {now} -> {value}")
        bus.write(spec.id, "moving_speed", moving_speed)  # RAM: written whatever the torque
    return changes


def _named(spec: ServoSpec) -> str:
    """``L1.lift (ID 1)`` (``ID 7`` for a servo without a joint name): the change lines' servo."""
    return servo_name(spec.id, {spec.id: spec.name})


def eeprom_wanted(spec: ServoSpec) -> dict[str, int]:
    """The EEPROM items :func:`configure` sets: no return delay, joint mode, the file's limits."""
    lo, hi = spec.limits_ticks or (0, spec.model.max_tick)
    return {"return_delay_time": 0, **spec.model.joint_mode, "cw_angle_limit": lo, "ccw_angle_limit": hi}


def _read_unchecked(bus: Bus, spec: ServoSpec, item: str) -> int:
    """One item, not raising for hardware-fault bits in the status packet (other errors raise)."""
    return bus.read_many(spec.id, (item,), check_hardware=False)[item]


def status_return_level_2(bus: Bus, spec: ServoSpec) -> None:
    """Make the servo acknowledge writes: at level 0/1 it does not, so write without waiting."""
    try:
        level = _read_unchecked(bus, spec, "status_return_level")  # answered from level 1 up
    except ServoTimeout:
        level = 0
    if level == 2:
        return
    bus.write_tx_only(spec.id, "status_return_level", 2)
    if _read_unchecked(bus, spec, "status_return_level") != 2:
        raise ServoError(spec.id, "write status_return_level=2", "the value did not stick", spec.protocol,
                         name=spec.name)


def restore_torque_limit(bus: Bus, spec: ServoSpec) -> list[str]:
    """Torque Limit 0 (an AX-12A's shutdown sets it so) means a limp servo: write it back to
    Max Torque (its power-on value); ServoHardwareError if it does not stick."""
    if not (spec.model.has("torque_limit") and spec.model.has("max_torque")):
        return []
    if _read_unchecked(bus, spec, "torque_limit") > 0:
        return []
    full = _read_unchecked(bus, spec, "max_torque")
    if full == 0:
        raise ServoError(spec.id, "check torque_limit", "Max Torque (EEPROM) is 0: the servo can give no "
                         "torque; write Max Torque (e.g. 1023) first", spec.protocol, name=spec.name)
    try:
        bus.write(spec.id, "torque_limit", full)
    except ServoHardwareError:
        pass  # the reply carries the condition's flag: judged by the read-back below
    if _read_unchecked(bus, spec, "torque_limit") == 0:
        _, error = bus.read_status(spec.id, ("torque_limit",), check_hardware=False)
        flags = [n for n in wire.decode_error(spec.protocol, error) if n in wire.HARDWARE_ERRORS1]
        raise ServoHardwareError(spec.id, "restore torque_limit", flags + [
            "shutdown persists: Torque Limit stays 0 (let it cool, check the supply, or power-cycle it)"],
            spec.protocol, name=spec.name)
    return [f"{_named(spec)}: torque_limit 0 -> {full} (restored after a shutdown)"]
