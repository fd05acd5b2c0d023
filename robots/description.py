"""Typed, immutable robot descriptions (what a robot YAML file becomes after validation)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping

from gaitrun.driver.models import ServoModel
from gaitrun.driver.protocol import Protocol
from gaitrun.errors import GaitParameterError

if TYPE_CHECKING:
    import numpy as np

# numpy is imported where angles come as arrays, not at module level: a robot file loads and is
# checked without it, so a bench command (torque, read, scan) or a virtual bus process starts
# without numpy's import (~0.13 s of CPU).


def check_hildebrand(D: float | None = None, phi: float | None = None) -> None:
    """The one check of the Hildebrand parameters' domains (those given): D in (0, 1),
    Phi_lat in [0, 1); GaitParameterError (a GaitError, exit 2) otherwise (robot files, gaits and the model all call it)."""
    if D is not None and not (math.isfinite(D) and 0.0 < D < 1.0):
        raise GaitParameterError(f"duty factor D must be within (0, 1), got {D:g}")
    if phi is not None and not (math.isfinite(phi) and 0.0 <= phi < 1.0):
        raise GaitParameterError(f"lateral phase lag phi must be within [0, 1), got {phi:g}")


def leg_name(index: int, side: str) -> str:
    """A contact's name: ``L1``, ``R2`` (legs; pairs from the head, 1-based) or ``S3`` (sidewinder modules)."""
    return f"{side}{index}"


class _Named(str, Enum):
    """An enum whose members are the names written in robot files and on the command line."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(m.value for m in cls)


class BodyMode(_Named):
    """Body-leg coordination: how phi_0 (phase_b = phase_c + phi_0) is chosen.

    ``offset`` is an explicitly given phi_0; the others are what a user names (``--body``,
    a robot file's ``gait.body_mode``): see :meth:`choices`.
    """

    NONE = "none"  # straight back, no body wave
    RULE = "rule"  # the paper's empirical rule
    GM = "gm"  # geometric-mechanics optimum
    OFFSET = "offset"  # phi_0 given explicitly

    @classmethod
    def choices(cls) -> tuple[str, ...]:
        """The modes a user names; ``offset`` is implied by giving a phase offset."""
        return tuple(m.value for m in cls if m is not cls.OFFSET)

    @property
    def shown(self) -> str:
        """How output names the mode: a ``--body`` choice, or that phi_0 was given (--phase-offset)."""
        return "phi_0 given" if self is BodyMode.OFFSET else self.value

    @property
    def choice(self) -> str | None:
        """The ``--body`` choice for machine output (JSON, meta.json); None when phi_0 was given."""
        return None if self is BodyMode.OFFSET else self.value


class JointKind(_Named):
    """What a joint does; its name in a robot file says it (L1.lift, P2.shoulder, body3, ...)."""

    LIFT = "lift"  # a leg's (or a coupled pair's rocker) up/down servo
    SHOULDER = "shoulder"  # a leg's fore/aft servo (eq. 3)
    BODY = "body"  # a legged robot's spine joint (eq. 4)
    LATERAL = "lateral"  # a sidewinder module's horizontal joint (the lateral wave)
    VERTICAL = "vertical"  # a sidewinder module's vertical joint (lifts the module like a leg)


LEG_JOINTS = (JointKind.LIFT, JointKind.SHOULDER)  # named <side><pair>.<kind>
CHAIN_JOINTS = (JointKind.BODY, JointKind.LATERAL, JointKind.VERTICAL)  # named <kind><index>
_JOINT_NAME = re.compile(
    rf"^(?:(?P<side>[LRP])(?P<pair>\d+)\.(?P<leg_kind>{'|'.join(LEG_JOINTS)})"
    rf"|(?P<chain_kind>{'|'.join(CHAIN_JOINTS)})(?P<index>\d+))$"
)


@dataclass(frozen=True)
class JointName:
    """What a joint's name says: its kind, its pair / joint / module number (1-based from the head,
    as written: 0 is the caller's to refuse) and, for leg joints, its side ('L', 'R', 'P')."""

    kind: JointKind
    index: int
    side: str | None


def parse_joint_name(name: str) -> JointName | None:
    """The one parser of joint names: ``L1.lift``, ``R2.shoulder``, ``P3.lift`` (a coupled pair),
    ``body1``, ``lateral4``, ``vertical2``; None for anything else (robot files, trajectory columns)."""
    m = _JOINT_NAME.match(name)
    if m is None:
        return None
    if m["side"]:
        return JointName(JointKind(m["leg_kind"]), int(m["pair"]), m["side"])
    return JointName(JointKind(m["chain_kind"]), int(m["index"]), None)


# Li, Zhang & Goldman 2013 resistive-force-theory Fourier coefficients (N/cm^3); they may be negative.
RFT_COEFFICIENTS = ("a00_n_per_cm3", "a10_n_per_cm3", "b01_n_per_cm3", "b11_n_per_cm3", "bm11_n_per_cm3",
                    "c01_n_per_cm3", "c11_n_per_cm3", "cm11_n_per_cm3", "d10_n_per_cm3")


class GroundModel(_Named):
    """A ground reaction force law and the parameters it takes (SI units; the laws themselves
    are in gaits.mechanics.ground). ``params``: the required parameter names, ``signed``: those
    that may be negative (every other one must not be), ``optional``: parameters a file may give
    (with their defaults when it does not)."""

    params: tuple[str, ...]
    signed: frozenset[str]
    optional: Mapping[str, float]

    def __new__(cls, value: str, params: tuple[str, ...], signed: tuple[str, ...] = (),
                optional: tuple[tuple[str, float], ...] = ()):
        member = str.__new__(cls, value)
        member._value_ = value
        member.params = params
        member.signed = frozenset(signed)
        member.optional = MappingProxyType(dict(optional))
        return member

    ISOTROPIC_COULOMB = ("isotropic_coulomb", ("mu",))
    ANISOTROPIC_COULOMB = ("anisotropic_coulomb", ("mu_forward", "mu_backward", "mu_lateral"))
    # belly_load_fraction: the share of the weight the belly carries on the medium (0: none)
    GRANULAR_RFT = ("granular_rft", RFT_COEFFICIENTS + ("foot_length_m", "foot_width_m"), RFT_COEFFICIENTS,
                    (("belly_load_fraction", 0.0),))


# ---- joint angle <-> servo ticks: the one home (joints, gaits, the loader, calibration call these) ----
def tick_affine(servo: ServoModel, zero_offset_deg: float, direction: int) -> tuple[float, float]:
    """(bias, scale) of ``ticks = bias + scale * angle_deg`` for a servo mounted with this zero offset
    and direction: bias is the zero offset on the servo's scale (``ServoModel.deg_to_tick``),
    scale the direction times the servo's ticks per degree."""
    return servo.deg_to_tick(zero_offset_deg), direction * servo.ticks_per_deg


def servo_ticks(servo: ServoModel, zero_offset_deg: float, direction: int, angle_deg):
    """Joint-frame degrees to servo ticks, unrounded (numpy arrays too)."""
    import numpy as np

    bias, scale = tick_affine(servo, zero_offset_deg, direction)
    return bias + scale * np.asarray(angle_deg, dtype=float)


def zero_offset_for(servo: ServoModel, direction: int, tick: int, angle_deg: float) -> float:
    """The zero offset (deg) that makes joint angle ``angle_deg`` command ``tick`` (calibration: a
    posed joint's tick and its pose angle): the inverse of :func:`servo_ticks` in the offset."""
    return float(servo.tick_to_deg(tick) - direction * angle_deg)


def limit_ticks(servo: ServoModel, zero_offset_deg: float, direction: int,
                limits_deg: tuple[float, float]) -> tuple[float, float]:
    """The joint limits as unrounded servo ticks, (low, high) whatever the direction:
    :func:`servo_ticks` of the two in Python floats (a robot file is checked without numpy)."""
    bias, scale = tick_affine(servo, zero_offset_deg, direction)
    lo, hi = sorted(bias + scale * float(x) for x in limits_deg)
    return lo, hi


def limits_off_scale(servo: ServoModel, zero_offset_deg: float, direction: int,
                     limits_deg: tuple[float, float]) -> str | None:
    """Why joint limits cannot be servo positions with this zero offset (they map outside
    0..max_tick by more than half a tick), or None."""
    lo, hi = limit_ticks(servo, zero_offset_deg, direction, limits_deg)
    if lo < -0.5 or hi > servo.max_tick + 0.5:
        return (f"with zero_offset_deg {zero_offset_deg:g} the limits map to ticks {round(lo)}..{round(hi)}, "
                f"outside 0..{servo.max_tick}")
    return None


@dataclass(frozen=True)
class Joint:
    """One servo-driven joint. Angles are degrees in the joint frame (docs/conventions.md signs).

    servo ticks = centre + (zero_offset_deg + direction * angle_deg) / deg_per_tick
    (:func:`tick_affine`: ``bias + scale * angle_deg``; :class:`TickMap` for many joints at once)
    """

    name: str
    id: int
    servo: ServoModel
    zero_offset_deg: float
    direction: int
    limits_deg: tuple[float, float]
    kind: JointKind
    index: int  # pair number, body-joint number or module number, 1-based from the head
    side: str | None  # 'L', 'R', 'P' (coupled pair, reports the left leg) or None

    @property
    def model(self) -> str:
        return self.servo.name

    @property
    def leg(self) -> str | None:
        """The contact this joint moves: its leg (a coupled pair's joints report the left leg),
        the module for a sidewinder's vertical joint; None for body and lateral joints."""
        if self.kind in LEG_JOINTS:
            return leg_name(self.index, "R" if self.side == "R" else "L")
        if self.kind is JointKind.VERTICAL:
            return leg_name(self.index, "S")
        return None

    @property
    def protocol(self) -> Protocol:
        return self.servo.protocol

    def to_ticks(self, angle_deg):
        """Joint-frame degrees to integer ticks (rounded, not clamped: limits are checked upstream)."""
        import numpy as np

        return np.rint(servo_ticks(self.servo, self.zero_offset_deg, self.direction, angle_deg)).astype(np.int64)

    def to_deg(self, ticks):
        """Integer ticks to joint-frame degrees."""
        import numpy as np

        servo_deg = self.servo.tick_to_deg(np.asarray(ticks, dtype=float))
        return (servo_deg - self.zero_offset_deg) * self.direction

    @property
    def tick_limits(self) -> tuple[int, int]:
        """The joint limits in ticks, ordered (low, high) whatever the direction."""
        lo, hi = limit_ticks(self.servo, self.zero_offset_deg, self.direction, self.limits_deg)
        return round(lo), round(hi)  # as to_ticks: both round half to even


@dataclass(frozen=True, eq=False)
class TickMap:
    """Joint angles (..., n_joints) to servo ticks for a robot's joints at once, :func:`tick_affine`'s
    ``bias + scale * angle`` per joint as arrays (the gait's table and tick; arrays of shape (n_joints,))."""

    bias: np.ndarray
    scale: np.ndarray

    @classmethod
    def of(cls, joints) -> "TickMap":
        import numpy as np

        bias, scale = zip(*(tick_affine(j.servo, j.zero_offset_deg, j.direction) for j in joints))
        return cls(np.array(bias), np.array(scale))

    def raw(self, angles_deg) -> np.ndarray:
        """Unrounded ticks of ``angles_deg`` (..., n_joints)."""
        import numpy as np

        return self.bias + self.scale * np.asarray(angles_deg)

    def ticks(self, angles_deg) -> np.ndarray:
        """Integer ticks (rounded, not clamped), as :meth:`Joint.to_ticks` of each joint."""
        import numpy as np

        return np.rint(self.raw(angles_deg)).astype(np.int64)


@dataclass(frozen=True)
class BusSettings:
    """A robot file's ``bus:`` section: how its servos are set (``driver.bus.Bus`` drives them)."""

    baud_rate: int = 1_000_000


@dataclass(frozen=True)
class Geometry:
    """Planar geometry for kinematics, mechanics and stability (SI units)."""

    body_length_m: float
    mass_kg: float
    segment_length_m: float  # distance between consecutive pair (or module) centres
    hip_half_width_m: float = 0.0  # spine to hip, legged robots
    leg_length_m: float = 0.0  # hip to foot, projected on the ground
    com_offset_m: float = 0.0  # centre of mass ahead (+) of the body's midpoint


@dataclass(frozen=True)
class Ground:
    model: GroundModel
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    # How the weight is shared among stance contacts (gaits/mechanics/ground.py): 'balance'
    # (force and moment balance about the centre of mass, minimum norm) or 'equal'.
    normal_loads: str = "balance"


@dataclass(frozen=True)
class GaitDefaults:
    amp_shoulder_deg: float | None  # A_theta (eq. 3); None for the sidewinder (no legs)
    amp_body_deg: float | None  # A_alpha (eq. 4); None = the sidewinder's 5.6*phi rad rule
    lift_stance_deg: float
    lift_swing_deg: float
    freq_hz: float
    body_mode: BodyMode = BodyMode.RULE
    lift_smoothing: float = 0.0  # fraction of the swing spent on each raised-cosine ramp
    D: float = 0.5
    phi: float = 0.5
    # the runs' ramps (runner/ramp.py): each takes at least this long, and longer where the ramps'
    # joint speed limit (--max-speed) needs it, so a shorter minimum never makes a ramp faster than that
    ramp_in_min_s: float = 2.0  # to the gait's first pose, from the positions read
    ramp_out_min_s: float = 1.0  # to neutral, after the cycles or a stop signal


@dataclass(frozen=True)
class Tracking:
    rigid_body: str | None = None
    forward_axis: str = "+Z"
    up_axis: str = "+Y"


@dataclass(frozen=True)
class Robot:
    name: str
    path: Path
    sha256: str
    description: str
    kind: str  # 'legged' or 'sidewinder'
    pairs: int  # leg pairs (0 for the sidewinder)
    coupled: bool  # one lift (rocker) and one shoulder (bar) servo per pair
    modules: int  # sidewinder modules (0 for legged robots)
    bus: BusSettings
    joints: tuple[Joint, ...]
    geometry: Geometry
    ground: Ground
    gait: GaitDefaults
    tracking: Tracking
    calibration_key: str | None = None  # the file's `calibration:` (where its calibration file is)
    calibration: Path | None = None  # the calibration file overlaid, if any (robots.calibration)
    calibration_sha256: str | None = None
    robot_id: str | None = None  # which physical robot: the file's `robot_id:` or --robot-id

    @property
    def state_name(self) -> str:
        """The name this physical robot's calibration and set-up progress are kept under:
        ``name``, or ``name-robot_id`` so copies of one robot file built twice keep apart."""
        return f"{self.name}-{self.robot_id}" if self.robot_id else self.name

    @property
    def leg_layout(self) -> tuple[tuple[int, bool], ...]:
        """(pair or module number, right side) of each contact, in :attr:`legs` order."""
        if self.kind == "sidewinder":
            return tuple((i, False) for i in range(1, self.modules + 1))
        return tuple((i, right) for i in range(1, self.pairs + 1) for right in (False, True))

    @property
    def legs(self) -> tuple[str, ...]:
        """Contact names head to tail: L1, R1, L2, R2, ... or S1..S7 for the sidewinder."""
        if self.kind == "sidewinder":
            return tuple(leg_name(i, "S") for i, _ in self.leg_layout)
        return tuple(leg_name(i, "R" if right else "L") for i, right in self.leg_layout)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(j.id for j in self.joints)

    @property
    def servo_names(self) -> dict[int, str]:
        """Servo ID -> joint name: what messages call each servo (``driver.bus_errors.servo_name``)."""
        return {j.id: j.name for j in self.joints}

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"{self.name} has no joint {name!r}")

    def joints_of(self, kind: JointKind) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.kind == kind)

    @property
    def bends(self) -> bool:
        """The robot has body (or lateral) joints to make a body wave; without them it has none."""
        return any(self.joints_of(k) for k in (JointKind.BODY, JointKind.LATERAL))
