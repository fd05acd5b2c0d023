"""What the model predicts for a gait: phase offset, BL/cycle, displacement, static stability.

``predict(robot, D, phi, body, phase_offset)`` is what ``gaitrun predict`` prints (the
coordination resolved as for a run, by ``coordination.resolve_coordination``). Prediction
and maps model ideal independent legs (docs/conventions.md), so coupled robots may have D != 0.5
here: such a prediction carries a note that it is an idealised model of a gait the robot cannot
run; a robot without body joints is predicted without a body wave whatever the body mode.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from gaitrun.gaits import hildebrand as hb
from gaitrun.gaits.coordination import BodyMode
from gaitrun.gaits.gait import make_gait
from gaitrun.gaits.mechanics.gm_coordination import (
    capability_notes,
    gait_body,
    gm_optimum,
    resolve_coordination,
    rule_gap_note,
)
from gaitrun.gaits.mechanics.kinematics import TWO_PI, Body, kinematics
from gaitrun.gaits.mechanics.optimize import (
    PATH_CACHE_SIZE,
    PATH_STEPS,
    YAW_TOLERANCE,
    path_displacement,
    travel,
    wrap,
)
from gaitrun.gaits.mechanics.stability import gait_stability, support_state
from gaitrun.robots.description import Robot, check_hildebrand

STABILITY_SAMPLES = 720


@dataclass(frozen=True)
class Prediction:
    robot: str
    D: float
    phi: float
    body: str | None  # the --body choice ('none' | 'rule' | 'gm'); None when phi_0 was given
    phase_offset: float | None  # rad; None with a straight back
    phase_offset_source: str
    bl_per_cycle: float
    displacement: dict  # x, y in body lengths, theta in rad (body frame at phase_c = 0)
    stability: float
    unstable: bool
    converged: bool
    steps: int
    yaw_per_cycle: float = 0.0  # rad: net turn per cycle (a gait turning walks a circle)
    yaw_tolerance: float = YAW_TOLERANCE  # rad/cycle: what gm accepts as straight
    notes: tuple[str, ...] = ()  # aliased wave, clamped setpoints, gm without a straight offset

    def as_json(self) -> dict:
        d = asdict(self)
        return {k: d[k] for k in ("robot", "D", "phi", "body", "phase_offset", "bl_per_cycle", "displacement",
                                  "yaw_per_cycle", "yaw_tolerance", "stability", "unstable")} | {
            "phase_offset_source": self.phase_offset_source, "converged": self.converged, "notes": list(self.notes)}


@lru_cache(maxsize=PATH_CACHE_SIZE)
def stability(body: Body, D: float, phi: float, phase_offset: float, amp_body: float | None = None,
              samples: int = STABILITY_SAMPLES) -> tuple[float, bool]:
    """(fraction of the cycle statically stable, any instant unstable) along the gait path (kept
    like :func:`~gaitrun.gaits.mechanics.optimize.path_displacement`'s paths: the same key)."""
    pc = np.arange(samples) * (TWO_PI / samples)
    kin = kinematics(body, D, phi, pc, hb.body_phase(pc, phase_offset), amp_body)
    return gait_stability(support_state(body, kin))


def predict(robot: Robot, D: float | None = None, phi: float | None = None, body: str | None = None,
            phase_offset: float | None = None, steps: int = PATH_STEPS, notes: bool = True) -> Prediction:
    """Predicted displacement per cycle and static stability of a gait (defaults: robot file).
    ``notes=False``: the numbers only, no notes (a rule gait's note compares it with gm's optimum,
    which costs a whole gm optimum: the campaign's model curves keep only the numbers)."""
    D = robot.gait.D if D is None else float(D)
    phi = robot.gait.phi if phi is None else float(phi)
    check_hildebrand(D, phi)
    c = resolve_coordination(robot, D, phi, body, phase_offset)
    mode, source = c.mode, c.source
    phi0 = c.phase_offset if c.undulating and robot.bends else None
    b = gait_body(robot, phi)
    amp = 0.0 if phi0 is None else None
    gait = make_gait(robot, D, phi, c, allow_clamp=True, ideal_legs=True)
    said = list(gait.notes)
    said += capability_notes(robot, D, mode)
    opt = gm_optimum(robot, D, phi) if mode is BodyMode.GM else None
    if opt is not None and opt.wave_path is not None and not opt.undulating:
        said.append("gm: a straight back travels further than any body-leg phase offset: no undulation")
    elif opt is not None and not opt.straight:
        said.append(f"gm: no phase offset in the whole scan turns less than {opt.yaw_tolerance:g} rad/cycle; "
                    f"the straightest one is used")
    if opt is not None and steps == PATH_STEPS:
        path = opt.path
    else:
        path = path_displacement(b, D, phi, phi0 or 0.0, steps, amp_body=amp)
    note = rule_gap_note(gait) if notes else None
    said += [note] if note else []
    frac, unstable = stability(b, D, phi, phi0 or 0.0, amp)
    x, y, th = path.displacement
    return Prediction(
        robot=robot.name, D=D, phi=phi, body=mode.choice, phase_offset=None if phi0 is None else wrap(phi0),
        phase_offset_source=source, bl_per_cycle=float(travel(b, path.displacement) / b.body_length),
        displacement={"x": float(x / b.body_length), "y": float(y / b.body_length), "theta": float(th)},
        stability=frac, unstable=unstable, converged=path.converged, steps=path.steps,
        yaw_per_cycle=float(th), yaw_tolerance=YAW_TOLERANCE, notes=tuple(said) if notes else (),
    )


SENSITIVITY_FACTORS = (0.8, 1.25)


@dataclass(frozen=True)
class Sensitivity:
    parameter: str  # a ground parameter of the robot file (or overlay)
    factor: float  # it was multiplied by this
    bl_per_cycle: float
    yaw_per_cycle: float  # rad


def sensitivity(robot: Robot, p: Prediction, factors: tuple[float, ...] = SENSITIVITY_FACTORS) -> list[Sensitivity]:
    """How the prediction ``p`` moves with each ground parameter, one at a time scaled by each factor,
    the gait (D, phi, its phi_0 or straight back) held: exact path integrals, no re-optimisation."""
    from gaitrun.robots.ground_overlay import with_ground_params

    out = []
    for name, value in robot.ground.params.items():
        for f in factors:
            b = gait_body(with_ground_params(robot, {name: float(value) * f}), p.phi)
            d = path_displacement(b, p.D, p.phi, p.phase_offset or 0.0,
                                  amp_body=0.0 if p.phase_offset is None else None).displacement
            out.append(Sensitivity(name, f, float(travel(b, d) / b.body_length), float(d[2])))
    return out
