"""A gait on a robot: Hildebrand parameters + body coordination -> every joint's setpoint.

:func:`make_gait` validates what the robot can do and precomputes index arrays, so that
:meth:`Gait.angles` for one tick is a handful of numpy operations (see benchmarks/).
"""

from __future__ import annotations

import array
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from gaitrun.errors import GaitError
from gaitrun.gaits import hildebrand as hb
from gaitrun.gaits.coordination import BodyMode, Coordination, built_in, rule
from gaitrun.robots.description import JointKind, Robot, TickMap, check_hildebrand

_TOL = 1e-9
LIFTING_JOINTS = (JointKind.LIFT.value, JointKind.VERTICAL.value)  # stance/swing angle (lift_angle)
WAVE_JOINTS = (JointKind.BODY.value, JointKind.LATERAL.value)  # the body wave (eq. 4)


@dataclass(frozen=True)
class Gait:
    robot: Robot
    D: float
    phi: float
    coordination: Coordination  # body-leg coordination: phi_0 and how it was chosen
    amp_shoulder_deg: float
    amp_body_deg: float
    freq_hz: float
    lift_smoothing: float
    ideal_legs: bool = False  # True: coupled pairs modelled as independent legs (prediction only)
    clamped: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # joint -> requested range

    # -- precomputed layout, filled in __post_init__ -----------------------------------
    def __post_init__(self) -> None:
        r = self.robot
        pair, right = (np.array(v) for v in zip(*r.leg_layout))
        leg_offset = hb.leg_offset(pair, self.phi, right)
        leg_of = {name: k for k, name in enumerate(r.legs)}
        kinds = np.array([j.kind.value for j in r.joints])
        follow = np.zeros(len(r.joints), dtype=np.int64)  # leg (for leg joints) or wave index
        for n, j in enumerate(r.joints):
            if j.leg is not None:
                follow[n] = leg_of[j.leg]
            else:
                follow[n] = j.index - 1
        lo = np.array([j.limits_deg[0] for j in r.joints])
        hi = np.array([j.limits_deg[1] for j in r.joints])
        lift_mask = np.isin(kinds, LIFTING_JOINTS)
        wave_mask = np.isin(kinds, WAVE_JOINTS)
        object.__setattr__(self, "_leg_offset", leg_offset)
        object.__setattr__(self, "_shoulder", np.flatnonzero(kinds == JointKind.SHOULDER.value))
        object.__setattr__(self, "_shoulder_leg", follow[kinds == JointKind.SHOULDER.value])
        object.__setattr__(self, "_lift", np.flatnonzero(lift_mask))
        object.__setattr__(self, "_lift_leg", follow[lift_mask])
        object.__setattr__(self, "_wave", np.flatnonzero(wave_mask))
        object.__setattr__(self, "_wave_joint", follow[wave_mask] + 1)  # body / lateral joint number
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_hi", hi)
        object.__setattr__(self, "tick_map", TickMap.of(r.joints))  # angles -> servo ticks (the joints' own map)
        object.__setattr__(self, "_clamp", bool(self.clamped))

    @property
    def phase_offset(self) -> float:
        """phi_0 in rad: phase_b = phase_c + phi_0."""
        return self.coordination.phase_offset

    # -- names -------------------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    @property
    def leg_names(self) -> tuple[str, ...]:
        return self.robot.legs

    @property
    def columns(self) -> list[str]:
        """Gait-table columns: phase_c, phase_b, joints (deg), contact.<leg> (0/1)."""
        return ["phase_c", "phase_b", *self.joint_names, *(f"contact.{leg}" for leg in self.leg_names)]

    # -- evaluation --------------------------------------------------------------------
    def phase_b(self, phase_c):
        return hb.body_phase(phase_c, self.phase_offset)

    def leg_phases(self, phase_c):
        """psi for every leg (..., n_legs), legs in ``leg_names`` order."""
        return np.mod(np.asarray(phase_c, dtype=float)[..., None] + self._leg_offset, hb.TWO_PI)

    def contacts(self, phase_c):
        """Exact contact state (..., n_legs) of eq. 2, never smoothed."""
        return hb.contact(self.leg_phases(phase_c), self.D)

    def angles(self, phase_c):
        """Every joint's angle (..., n_joints) in degrees, joint frame, robot-file order."""
        phase_c = np.asarray(phase_c, dtype=float)
        return self._angles(phase_c, self.leg_phases(phase_c))

    def pose(self, phase_c):
        """(angles, contacts) at ``phase_c`` from one computation of the leg phases (the tick's call)."""
        phase_c = np.asarray(phase_c, dtype=float)
        psi = self.leg_phases(phase_c)
        return self._angles(phase_c, psi), hb.contact(psi, self.D)

    def cycle_table(self, phases: int = 8192, tolerance_deg: float = 1e-4) -> "CycleTable":
        """A per-cycle table of this gait for the tick (see :class:`CycleTable`)."""
        return CycleTable(self, phases, tolerance_deg)

    def _angles(self, phase_c: np.ndarray, psi: np.ndarray, clamp: bool = True) -> np.ndarray:
        g = self.robot.gait
        out = np.empty(phase_c.shape + (len(self.robot.joints),))
        out[..., self._shoulder] = hb.shoulder_angle(psi[..., self._shoulder_leg], self.D, self.amp_shoulder_deg)
        out[..., self._lift] = hb.lift_angle(psi[..., self._lift_leg], self.D, g.lift_stance_deg,
                                             g.lift_swing_deg, self.lift_smoothing)
        out[..., self._wave] = hb.body_wave(self.phase_b(phase_c)[..., None], self._wave_joint, self.phi,
                                            self.amp_body_deg)
        if clamp and self._clamp:
            np.clip(out, self._lo, self._hi, out=out)
        return out

    def ticks(self, phase_c):
        """Servo ticks (..., n_joints) for :meth:`angles` (zero offset and direction applied)."""
        return self.angles_to_ticks(self.angles(phase_c))

    def angles_to_ticks(self, angles_deg):
        """Servo ticks of joint angles (..., n_joints): :meth:`TickMap.ticks` of the robot's joints."""
        return self.tick_map.ticks(angles_deg)

    def table(self, samples: int = 100) -> np.ndarray:
        """The gait table (samples x columns) at phase_c = 2 pi k / samples."""
        phase_c = hb.TWO_PI * np.arange(samples) / samples
        return np.column_stack([phase_c, self.phase_b(phase_c), self.angles(phase_c), self.contacts(phase_c)])

    def joint_ranges(self) -> dict[str, tuple[float, float]]:
        """Each joint's exact (min, max) over a cycle, from the formulas' extremes."""
        return {n: r for n, r in zip(self.joint_names, _analytic_ranges(self))}

    @property
    def notes(self) -> tuple[str, ...]:
        """What differs from the gait as requested: an aliased wave, clamped setpoints (run
        prints them, run logs record them, predict and map report them)."""
        out = []
        if self.phi > 0.5 and self.amp_body_deg and self.robot.kind == "sidewinder":
            f = float(hb.spatial_frequency(self.phi))
            out.append(f"aliased: Phi_lat = {self.phi:g} > 0.5 lags each lateral joint by more than half a wave: "
                       f"it is the wave of spatial frequency 1 - Phi_lat = {f:g} travelling the other way "
                       f"(amplitude rule 5.6 x {f:g} rad = {self.amp_body_deg:.1f} deg)")
        if self.clamped:
            (name, (lo, hi)), *_ = self.clamped.items()
            lim = self.robot.joint(name).limits_deg
            out.append(f"clamped: {', '.join(self.clamped)} would reach {lo:.1f}..{hi:.1f} deg, beyond the limits "
                       f"{lim[0]:g}..{lim[1]:g} deg; setpoints are clipped to the limits")
        return tuple(out)

    def describe(self) -> dict:
        """Parameters as plain data (run logs, JSON)."""
        return {
            "D": self.D, "phi": self.phi, "body": self.coordination.mode.choice, "phase_offset": self.phase_offset,
            "phase_offset_source": self.coordination.source,
            "amp_shoulder_deg": self.amp_shoulder_deg, "amp_body_deg": self.amp_body_deg,
            "freq_hz": self.freq_hz, "lift_smoothing": self.lift_smoothing,
            "clamped": {k: list(v) for k, v in self.clamped.items()},
            "notes": list(self.notes),
        }


class CycleTable:
    """A gait's joint angles at ``phases`` phases over one cycle, linearly interpolated; contacts exact.

    The tick's setpoint costs one table row and a multiply-add instead of the formulas: the table
    holds every joint's angle and its servo-tick value (unrounded) at phase_c = 2 pi k / N and the
    differences to the next row. Contacts are computed from the phase itself (eq. 2), never from
    the table. Lift joints without smoothing are steps (eq. 2's contact), so they are set from the
    exact contact, not interpolated. Clamping (``allow_clamp``) is applied after interpolation.
    ``N`` starts at ``phases`` and doubles (up to 2^16) until the interpolation error at every
    cell's midpoint is within ``tolerance_deg``; ``max_error_deg`` is that measured error.
    """

    MAX_PHASES = 1 << 16

    def __init__(self, gait: Gait, phases: int = 8192, tolerance_deg: float = 1e-4) -> None:
        g, r = gait, gait.robot
        self.gait = gait
        n_joints = len(r.joints)
        step = g.lift_smoothing <= 0.0
        self._steps = [(int(j), int(leg)) for j, leg in zip(g._lift, g._lift_leg)] if step else []
        smooth = np.ones(n_joints, dtype=bool)
        smooth[[j for j, _ in self._steps]] = False
        n = int(phases)
        while True:
            grid = hb.TWO_PI * np.arange(n + 1) / n
            angles = g._angles(grid, g.leg_phases(grid), clamp=False)
            mid = hb.TWO_PI * (np.arange(n) + 0.5) / n
            exact = g._angles(mid, g.leg_phases(mid), clamp=False)
            err = np.abs(0.5 * (angles[:-1] + angles[1:]) - exact)[:, smooth]
            self.max_error_deg = float(err.max()) if err.size else 0.0
            if self.max_error_deg <= tolerance_deg or 2 * n > self.MAX_PHASES:
                break
            n *= 2
        self.phases = n
        values = np.hstack([angles, g.tick_map.raw(angles)])  # angle (deg) | servo tick (unrounded)
        # flat arrays of Python floats: as the tick calls it (caches cold) a slice and a list
        # comprehension cost less than numpy's per-call overhead (filled from the arrays' bytes: one
        # copy, where one float at a time took 70 ms of the myriapod's 100)
        self._rows = array.array("d", values[:-1].tobytes())  # float64, copied in C order
        self._slopes = array.array("d", np.diff(values, axis=0).tobytes())
        self._width = values.shape[1]
        # the same numbers as (N, width) arrays for the many-phase methods (views of them, no copy)
        self._row_array = np.frombuffer(self._rows, dtype=float).reshape(n, self._width)
        self._slope_array = np.frombuffer(self._slopes, dtype=float).reshape(n, self._width)
        self._per_rad = n / hb.TWO_PI
        self._n_joints = n_joints
        self._leg_offset = g._leg_offset.tolist()
        self._stance_limit = hb.TWO_PI * g.D
        lift = r.gait
        self._step_angle = (lift.lift_stance_deg, lift.lift_swing_deg)
        self._bias, self._scale = g.tick_map.bias.tolist(), g.tick_map.scale.tolist()  # the map as Python floats
        self._limits = list(zip(g._lo.tolist(), g._hi.tolist())) if g._clamp else None

    def contacts(self, phase_c: float) -> list[bool]:
        """Exact eq. 2 contacts at one phase, legs in ``leg_names`` order (as ``Gait.contacts``)."""
        two_pi, limit = hb.TWO_PI, self._stance_limit
        return [(phase_c + o) % two_pi < limit for o in self._leg_offset]

    def setpoint(self, phase_c: float) -> tuple[list[float], list[int], list[bool]]:
        """(angles in deg, servo ticks, contacts) at one ``phase_c`` in [0, 2 pi): the tick's call."""
        x = phase_c * self._per_rad
        i = min(int(x), self.phases - 1)
        f, k, w = x - i, i * self._width, self._width
        values = [r + f * s for r, s in zip(self._rows[k:k + w], self._slopes[k:k + w])]
        nj = self._n_joints
        angles, ticks = values[:nj], values[nj:]
        contacts = self.contacts(phase_c)
        if self._steps or self._limits:
            for j, leg in self._steps:
                angles[j] = self._step_angle[not contacts[leg]]
            if self._limits:
                angles = [min(max(a, lo), hi) for a, (lo, hi) in zip(angles, self._limits)]
            ticks = [b + s * a for a, b, s in zip(angles, self._bias, self._scale)]
        return angles, [round(t) for t in ticks], contacts

    def setpoints(self, phase_c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`setpoint` at many phases at once: (angles (n, n_joints), ticks, contacts (n, n_legs)),
        the same arithmetic element by element, so the same numbers bit for bit (tests check it)."""
        p = np.asarray(phase_c, dtype=float).ravel()
        nj = self._n_joints
        x = p * self._per_rad
        i = np.minimum(x.astype(np.int64), self.phases - 1)
        values = self._row_array[i] + (x - i)[:, None] * self._slope_array[i]
        angles, ticks = values[:, :nj], values[:, nj:]
        contacts = (p[:, None] + np.asarray(self._leg_offset)) % hb.TWO_PI < self._stance_limit
        if self._steps or self._limits:
            for j, leg in self._steps:
                angles[:, j] = np.where(contacts[:, leg], *self._step_angle)
            if self._limits:
                lo, hi = np.array(self._limits).T
                angles = np.minimum(np.maximum(angles, lo), hi)
            ticks = np.asarray(self._bias) + np.asarray(self._scale) * angles
        return angles, np.rint(ticks).astype(np.int64), contacts

    def tick_pieces(self) -> tuple[list[float], list[list[int]]]:
        """The servo ticks of :meth:`setpoint` over the cycle as a step function: ``(breaks, ticks)``
        with ``breaks[0] = 0`` such that ``setpoint(p)[1] == ticks[k]`` for ``breaks[k] <= p <
        breaks[k + 1]`` (the last piece ends at 2 pi), so a tick can look its goals up.

        Within a table cell every joint's tick is linear in the phase, so its rounding changes
        exactly where it crosses a half tick: those crossings, and the contact transitions where
        unsmoothed lifts step, are the only places the ticks can change. Each piece's ticks are
        :meth:`setpoint`'s own at the piece's midpoint (:meth:`setpoints`); neighbours with equal ticks are merged.
        """
        nj, rows, slopes = self._n_joints, self._row_array, self._slope_array
        if self._steps or self._limits:  # setpoint recomputes the ticks from the (clamped) angles
            bias, scale = np.asarray(self._bias), np.asarray(self._scale)
            start, rise = bias + scale * rows[:, :nj], scale * slopes[:, :nj]
        else:
            start, rise = rows[:, nj:], slopes[:, nj:]
        low, high = np.minimum(start, start + rise), np.maximum(start, start + rise)
        first, last = np.ceil(low - 0.5), np.floor(high - 0.5)  # half ticks k + 0.5 inside the cell
        count = np.where(rise != 0.0, np.maximum(0, last - first + 1), 0).astype(np.int64)
        cell, joint = np.nonzero(count)
        reps = count[cell, joint]
        cell, joint = np.repeat(cell, reps), np.repeat(joint, reps)
        k = first[cell, joint] + np.arange(len(cell)) - np.repeat(np.cumsum(reps) - reps, reps)
        crossings = (cell + (k + 0.5 - start[cell, joint]) / rise[cell, joint]) / self._per_rad
        transitions = [(x - o) % hb.TWO_PI for o in self._leg_offset for x in (0.0, self._stance_limit)]
        edges = np.unique(np.concatenate([[0.0], crossings, transitions]))
        edges = edges[(edges >= 0.0) & (edges < hb.TWO_PI)]
        mids = 0.5 * (edges + np.append(edges[1:], hb.TWO_PI))
        values = self.setpoints(mids)[1]
        change = np.ones(len(edges), dtype=bool)
        change[1:] = (values[1:] != values[:-1]).any(axis=1)
        return edges[change].tolist(), values[change].tolist()

    def angles(self, phase_c) -> np.ndarray:
        """Interpolated angles (..., n_joints) at any array of phases (tests, benchmarks)."""
        phase_c = np.asarray(phase_c, dtype=float)
        flat = [self.setpoint(float(p))[0] for p in phase_c.ravel()]
        return np.asarray(flat).reshape(phase_c.shape + (self._n_joints,))


def _analytic_ranges(g: Gait) -> list[tuple[float, float]]:
    stance, swing = g.robot.gait.lift_stance_deg, g.robot.gait.lift_swing_deg
    out = []
    for j in g.robot.joints:
        if j.kind is JointKind.SHOULDER:
            a = abs(g.amp_shoulder_deg)
        elif j.kind in WAVE_JOINTS:
            a = abs(g.amp_body_deg)
        else:
            out.append((min(stance, swing), max(stance, swing)))
            continue
        out.append((-a, a))
    return out


def gait_amplitudes(robot: Robot, phi: float, amp_shoulder_deg: float | None = None,
                    amp_body_deg: float | None = None) -> tuple[float, float]:
    """(A_theta, A_alpha) in degrees a gait uses: the given ones, else the robot file's; the
    sidewinder has no shoulders and, without an amplitude anywhere, A_alpha = 5.6 phi rad."""
    d = robot.gait
    if not robot.bends:
        return float(d.amp_shoulder_deg or 0.0), 0.0  # no body joints: no body wave, whatever is asked
    if robot.kind == "sidewinder":
        if amp_body_deg is not None:
            return 0.0, float(amp_body_deg)
        return 0.0, hb.sidewinder_amplitude_deg(phi) if d.amp_body_deg is None else float(d.amp_body_deg)
    a_s = d.amp_shoulder_deg if amp_shoulder_deg is None else amp_shoulder_deg
    a_b = d.amp_body_deg if amp_body_deg is None else amp_body_deg
    return float(a_s or 0.0), float(a_b or 0.0)


def make_gait(robot: Robot, D: float | None = None, phi: float | None = None,
              coordination: Coordination | None = None, *, amp_shoulder_deg: float | None = None,
              amp_body_deg: float | None = None, freq_hz: float | None = None,
              lift_smoothing: float | None = None, allow_clamp: bool = False,
              ideal_legs: bool = False) -> Gait:
    """Build and validate a gait; defaults come from the robot file's ``gait`` section.

    ``coordination``: a resolved body-leg coordination (gaits.coordination: straight, rule,
    explicit; gaits.mechanics.gm_coordination: gm, and the dispatcher from --body/--phase-offset);
    None takes the robot file's body mode if it is none or rule. Raises GaitError with the
    reason for anything the robot cannot do; ``allow_clamp`` turns out-of-limit setpoints into
    clamped ones, listed in ``Gait.clamped``.
    """
    d = robot.gait
    D = d.D if D is None else float(D)
    phi = d.phi if phi is None else float(phi)
    check_hildebrand(D, phi)
    if robot.coupled and not ideal_legs and abs(D - 0.5) > _TOL:
        raise GaitError(
            f"use --D 0.5: {robot.name} walks only at D = 0.5 (got D = {D:g}); it drives each leg pair with "
            "one rocker lift and one bar shoulder, the rocker cannot lift both feet and the bar mirrors the legs, "
            "so eq. 3 holds on both sides only at D = 0.5")
    freq = d.freq_hz if freq_hz is None else float(freq_hz)
    if not freq > 0 or not np.isfinite(freq):
        raise GaitError(f"gait frequency must be positive, got {freq:g} Hz")
    smoothing = d.lift_smoothing if lift_smoothing is None else float(lift_smoothing)
    if not 0.0 <= smoothing <= 0.5:
        raise GaitError(f"lift smoothing must be within 0..0.5 of the swing, got {smoothing:g}")

    coordination = built_in(robot, D, phi) if coordination is None else coordination
    if not isinstance(coordination, Coordination):
        raise TypeError(f"make_gait takes a resolved Coordination, got {coordination!r}")
    if coordination.mode is BodyMode.RULE and coordination != rule(robot, D, phi):
        raise GaitError(f"the rule coordination given was built for another gait than D = {D:g}, phi = {phi:g}")
    a_s, a_b = gait_amplitudes(robot, phi, amp_shoulder_deg, amp_body_deg)
    if not coordination.undulating:
        a_b = 0.0

    gait = Gait(robot=robot, D=D, phi=phi, coordination=coordination, amp_shoulder_deg=a_s, amp_body_deg=a_b,
                freq_hz=freq, lift_smoothing=smoothing, ideal_legs=ideal_legs)
    over = {n: r for n, r, j in zip(gait.joint_names, _analytic_ranges(gait), robot.joints)
            if r[0] < j.limits_deg[0] - _TOL or r[1] > j.limits_deg[1] + _TOL}
    if over and not allow_clamp:
        name, (lo, hi) = next(iter(over.items()))
        lim = robot.joint(name).limits_deg
        more = f" (and {len(over) - 1} more joint{'s' if len(over) > 2 else ''})" if len(over) > 1 else ""
        raise GaitError(f"{name} would reach {lo:g}..{hi:g} deg, beyond its limits {lim[0]:g}..{lim[1]:g}"
                        f"{more}; lower the amplitude or allow clamping")
    if over:
        gait = replace(gait, clamped=MappingProxyType(over))
    return gait
