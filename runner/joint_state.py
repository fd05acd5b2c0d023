"""A robot's joints as the bench commands show them: choosing joints by name, reading their
state (joint-frame angle and raw ticks, goal, load, temperature, voltage, hardware errors,
moving), and moving one within its limits with a bounded-speed ramp."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

from gaitrun.errors import ArgumentError, GaitrunError


def select(robot, names: Sequence[str] | None):
    """The joints called ``names`` (all when empty), in robot-file order; a one-line error otherwise."""
    if not names:
        return list(robot.joints)
    known = set(robot.joint_names)
    for name in names:
        if name not in known:
            raise ArgumentError(f"{robot.name} has no joint {name!r} (joints: {', '.join(robot.joint_names)})")
    return [j for j in robot.joints if j.name in names]


@dataclass(frozen=True)
class JointState:
    name: str
    id: int
    ticks: int
    angle_deg: float  # joint frame (calibration applied)
    goal_deg: float | None = None
    load: float | None = None  # in load_unit: % of maximum torque, or mA for servos that report current
    load_unit: str = ""  # "%", "mA", or "" when the model reports neither
    temperature_c: int | None = None
    voltage_v: float | None = None
    errors: tuple[str, ...] = ()
    moving: bool | None = None
    torque: bool | None = None

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def load_value(model, raw: int) -> tuple[float | None, str]:
    """(Present Load or Present Current, its unit) decoded by the register's own unit
    (``driver.units``: % of maximum, or mA); (None, "") for a model that reports neither."""
    for name in ("present_load", "present_current"):
        if model.has(name):
            unit = model.unit(name)
            return float(unit.decode(raw)) + 0.0, unit.symbol
    return None, ""


def load_text(model, raw: int) -> str:
    """:func:`load_value` as text with its unit: ``-50.0%``, ``+12mA`` ('' when none)."""
    return format_load(*load_value(model, raw))


def format_load(value: float | None, unit: str) -> str:
    if value is None:
        return ""
    return f"{value:+.0f}mA" if unit == "mA" else f"{value:+.1f}{unit}"


def read_angles(bus, joints) -> list[JointState]:
    """Present position of each joint: raw ticks and joint-frame degrees."""
    ticks = bus.read_positions([j.id for j in joints])
    return [JointState(j.name, j.id, ticks[j.id], float(j.to_deg(ticks[j.id])) + 0.0) for j in joints]  # no -0.0


def read_full(bus, joints) -> list[JointState]:
    """Everything the monitor shows: health (one read per servo group) and one block read per
    servo covering its position, goal, load, moving and torque items. A servo reporting a
    hardware fault is shown with it, not raised (``check_hardware=False``)."""
    health = {h.id: h for h in bus.read_health([j.id for j in joints])}
    out = []
    for j in joints:
        model, h = j.servo, health[j.id]
        load_item = "present_load" if model.has("present_load") else "present_current"
        names = ["present_position", "goal_position", "moving", "torque_enable"]
        names += [load_item] if model.has(load_item) else []
        get = bus.read_many(j.id, names, check_hardware=False).__getitem__
        tick, goal = get("present_position"), get("goal_position")
        load, unit = load_value(model, get(load_item)) if model.has(load_item) else (None, "")
        out.append(JointState(j.name, j.id, tick, float(j.to_deg(tick)) + 0.0, float(j.to_deg(goal)) + 0.0, load,
                              unit, h.temperature, h.voltage, h.errors, bool(get("moving")), bool(get("torque_enable"))))
    return out


def check_within_limits(joint, angle_deg: float) -> None:
    lo, hi = joint.limits_deg
    if not lo <= angle_deg <= hi:
        raise GaitrunError(f"{joint.name}: {angle_deg:g} deg is outside its limits {lo:g}..{hi:g} deg "
                           "(limits_deg in the robot file)")


def hold_here(bus, joints) -> dict[int, int]:
    """Goal Position := Present Position for each joint before torque goes on (so enabling
    torque does not jump to a stale goal); refuses a joint resting outside its limits."""
    states = read_angles(bus, joints)
    for j, s in zip(joints, states):
        lo, hi = j.limits_deg
        if not lo - 0.5 <= s.angle_deg <= hi + 0.5:
            raise GaitrunError(f"{j.name} rests at {s.angle_deg:+.1f} deg, outside its limits {lo:g}..{hi:g}: turn it "
                               "into range by hand first (torque stays off)")
    ticks = {s.id: s.ticks for s in states}
    bus.write_goal_ticks(ticks)
    return ticks


def ramp_to(bus, joint, target_deg: float, speed_dps: float, rate_hz: float = 50.0,
            clock=time.monotonic, sleep=time.sleep) -> tuple[float, float]:
    """Raised-cosine move of one joint from where it is to ``target_deg`` (within its limits),
    peak speed ``speed_dps``; torque must be on. Returns (start deg, duration s)."""
    import numpy as np  # here, not at the top: reading and torque commands start without numpy

    from gaitrun.runner.ramp import ramp_duration, ramp_pose

    check_within_limits(joint, target_deg)
    start = read_angles(bus, [joint])[0].angle_deg
    duration = ramp_duration(np.array([start]), np.array([target_deg]), speed_dps, 0.0)
    lo, hi = joint.limits_deg
    t0 = clock()
    while True:
        t = clock() - t0
        angle = float(np.clip(ramp_pose(np.array([start]), np.array([target_deg]), t, duration)[0], lo, hi))
        bus.write_goal_ticks({joint.id: int(joint.to_ticks(angle))})
        if t >= duration:
            return start, duration
        sleep(1.0 / rate_hz)


def settle(bus, joint, timeout_s: float = 2.0, clock=time.monotonic, sleep=time.sleep) -> bool:
    """Wait until the servo reports Moving = 0 (True) or ``timeout_s`` passes (False)."""
    deadline = clock() + timeout_s
    while clock() < deadline:
        if not bus.read(joint.id, "moving"):
            return True
        sleep(0.02)
    return False
