"""The gm body-leg phase offset phi_0: maximise travel per cycle along phase_b = phase_c + phi_0
among offsets that go straight (|net yaw per cycle| <= YAW_TOLERANCE).

Scan: one batched solve of xi(Phi, (1, 1)) on an m x m torus grid gives, for every one of the m
lines phase_b = phase_c + 2 pi k / m, the exact body velocity at m points along it, hence the
displacement per cycle of every line at once (product of exponentials). Refine: exact path
integrals (``steps`` points) of 9 offsets spanning the best line's neighbours, in one batched
solve; the vertex of the parabola through the best three is evaluated exactly and kept if it
is better. (A sequential scipy.optimize.minimize_scalar refinement of the same scan gave the
same BL/cycle to five digits and phi_0 within 0.025 rad, the maxima being flat, for 40 % more
time in total; benchmarks/README.md.) The solves start from neighbouring shapes' answers: the scan
from a half-size grid's, the refinement from the scan's (bilinear on the torus); the answers are
the same balances (to the solver's tolerance), reached in fewer iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitrun.gaits import hildebrand as hb
from gaitrun.gaits.mechanics.connection import body_velocity, diagonal_lines, shape_grid, torus_interpolate
from gaitrun.gaits.mechanics.integrate import integrate
from gaitrun.gaits.mechanics.kinematics import TWO_PI, Body

SCAN_GRID = 48
COARSE_MIN = 16  # an even scan grid at least this fine is started from the half-size grid's solution
PATH_STEPS = 240
# gm keeps to offsets whose net yaw per cycle is at most this (rad/cycle): a gait turning theta per
# cycle walks a circle of circumference 2 pi / theta cycles; 0.05 rad/cycle is a 126-cycle circle.
YAW_TOLERANCE = 0.05


def travel(body: Body, disp: np.ndarray) -> np.ndarray:
    """Travel per cycle in metres: forward x for legged robots; for the sidewinder, which
    moves mostly across its body axis, the length of the net translation."""
    if body.legged:
        return disp[..., 0]
    return np.hypot(disp[..., 0], disp[..., 1])


@dataclass(frozen=True)
class PathResult:
    displacement: np.ndarray  # (3,) x, y [m], theta [rad] per cycle
    converged: bool
    max_residual: float
    steps: int


def path_displacement(body: Body, D: float, phi: float, phase_offset: float, steps: int = PATH_STEPS,
                      amp_body: float | None = None, start: float = 0.0, scan: "Scan | None" = None) -> PathResult:
    """Exact displacement per cycle along phase_b = phase_c + phase_offset (midpoint steps); the
    solver starts from the body velocities of ``scan`` (same gait), interpolated, when given."""
    h = TWO_PI / steps
    pc = start + (np.arange(steps) + 0.5) * h
    pb = hb.body_phase(pc, phase_offset)
    sol = body_velocity(body, D, phi, pc, pb, 1.0, 1.0, amp_body, start=_guess(scan, pc, pb))
    return PathResult(integrate(sol.xi, h), sol.all_converged, float(sol.residual.max()), steps)


@dataclass(frozen=True)
class Scan:
    phase_offsets: np.ndarray  # (m,)
    displacement: np.ndarray  # (m, 3)
    converged: bool
    xi: np.ndarray | None = None  # (m, m, 3) body velocity on the grid (shape_grid layout)


def scan_phase_offsets(body: Body, D: float, phi: float, m: int = SCAN_GRID,
                       amp_body: float | None = None) -> Scan:
    """Displacement per cycle of the m lines phase_offset = 2 pi k / m, from one m x m solve (started
    from the (m/2) x (m/2) grid's solution, interpolated, for an even m >= COARSE_MIN)."""
    pc, pb = (g.ravel() for g in shape_grid(m))
    start = None
    if m % 2 == 0 and m >= COARSE_MIN:
        cc, cb = (g.ravel() for g in shape_grid(m // 2))
        coarse = body_velocity(body, D, phi, cc, cb, 1.0, 1.0, amp_body).xi.reshape(m // 2, m // 2, 3)
        start = torus_interpolate(coarse, pc, pb)
    sol = body_velocity(body, D, phi, pc, pb, 1.0, 1.0, amp_body, start=start)
    grid = sol.xi.reshape(m, m, 3)
    xi = diagonal_lines(grid)  # (k, i, 3): line k, point i along it
    return Scan(np.arange(m) * (TWO_PI / m), integrate(xi, TWO_PI / m), sol.all_converged, grid)


@dataclass(frozen=True)
class Optimum:
    phase_offset: float  # rad, wrapped to (-pi, pi]
    path: PathResult
    scan: Scan
    evaluations: int
    yaw_tolerance: float = YAW_TOLERANCE  # rad per cycle
    straight: bool = True  # some offset turned at most yaw_tolerance per cycle

    @property
    def yaw_per_cycle(self) -> float:
        return float(self.path.displacement[2])

    @property
    def source(self) -> str:
        head = (f"gm: scan of {self.scan.phase_offsets.size} lines phase_b = phase_c + phi_0 on the torus, "
                f"refined by {self.evaluations} exact path integrals of {self.path.steps} steps; ")
        if self.straight:
            return head + (f"maximises predicted travel per cycle among offsets with |net yaw| <= "
                           f"{self.yaw_tolerance:g} rad/cycle")
        return head + (f"no offset turns less than {self.yaw_tolerance:g} rad/cycle: the straightest one is used "
                       f"(|yaw| {abs(self.yaw_per_cycle):.3g} rad/cycle; the robot walks a circle)")


def _guess(scan: Scan | None, pc, pb):
    """Starting body velocities for the solver at shapes (pc, pb): the scan's, interpolated (or None)."""
    return None if scan is None or scan.xi is None else torus_interpolate(scan.xi, pc, pb)


def wrap(angle: float) -> float:
    """To (-pi, pi]."""
    a = float(np.mod(angle + np.pi, TWO_PI) - np.pi)
    return np.pi if a == -np.pi else a


def offsets_displacement(body: Body, D: float, phi: float, offsets: np.ndarray, steps: int = PATH_STEPS,
                         amp_body: float | None = None, scan: Scan | None = None) -> tuple[np.ndarray, bool]:
    """Exact displacement per cycle (k, 3) of several lines phase_offset[k], in one solve (started from
    the scan's body velocities, interpolated, when given)."""
    h = TWO_PI / steps
    pc = (np.arange(steps) + 0.5) * h
    offsets = np.asarray(offsets, dtype=float)
    pc, pb = np.tile(pc, offsets.size), hb.body_phase(pc[None, :], offsets[:, None]).ravel()
    sol = body_velocity(body, D, phi, pc, pb, 1.0, 1.0, amp_body, start=_guess(scan, pc, pb))
    return integrate(sol.xi.reshape(offsets.size, steps, 3), h), sol.all_converged


def optimal_phase_offset(body: Body, D: float, phi: float, m: int = SCAN_GRID, steps: int = PATH_STEPS,
                         points: int = 9, yaw_tolerance: float = YAW_TOLERANCE) -> Optimum:
    """phi_0 maximising travel per cycle among offsets whose |net yaw per cycle| <= yaw_tolerance
    (a gait turning theta per cycle walks a circle: no long-run progress): torus scan, batched
    local refinement, parabolic vertex. If no offset qualifies, the one turning least is used
    (``Optimum.straight`` False, and its source says so)."""
    scan = scan_phase_offsets(body, D, phi, m)
    straight = bool((np.abs(scan.displacement[:, 2]) <= yaw_tolerance).any())
    k = int(np.argmax(_score(body, scan.displacement, yaw_tolerance, straight)))
    h = TWO_PI / m
    offsets = scan.phase_offsets[k] + np.linspace(-h, h, points)
    disp, converged = offsets_displacement(body, D, phi, offsets, steps, scan=scan)
    if straight and not (np.abs(disp[:, 2]) <= yaw_tolerance).any():  # the coarse scan was too optimistic
        straight = False
    score = _score(body, disp, yaw_tolerance, straight)
    j = int(np.argmax(score))
    best = PathResult(disp[j], converged, 0.0, steps)
    phi0, evaluations = float(offsets[j]), points
    if 0 < j < points - 1 and np.isfinite(score[j - 1: j + 2]).all():
        y0, y1, y2 = score[j - 1], score[j], score[j + 1]
        curv = y0 - 2 * y1 + y2
        if curv < 0:
            vertex = float(offsets[j] + 0.5 * (y0 - y2) / curv * (offsets[1] - offsets[0]))
            cand = path_displacement(body, D, phi, vertex, steps, scan=scan)
            evaluations += 1
            if _score(body, cand.displacement[None], yaw_tolerance, straight)[0] > score[j]:
                best, phi0 = cand, vertex
    return Optimum(phase_offset=wrap(phi0), path=best, scan=scan, evaluations=evaluations,
                   yaw_tolerance=yaw_tolerance, straight=straight)


def _score(body: Body, disp: np.ndarray, yaw_tolerance: float, straight: bool) -> np.ndarray:
    """What gm maximises: travel where |yaw| <= tolerance (else -inf); without any such offset, -|yaw|."""
    yaw = np.abs(disp[..., 2])
    if not straight:
        return -yaw
    return np.where(yaw <= yaw_tolerance, travel(body, disp), -np.inf)
