"""The gm body-leg phase offset phi_0: maximise travel per cycle along phase_b = phase_c + phi_0.

Scan: one batched solve of xi(Phi, (1, 1)) on an m x m torus grid gives, for every one of the m
lines phase_b = phase_c + 2 pi k / m, the exact body velocity at m points along it, hence the
displacement per cycle of every line at once (product of exponentials). Refine: scipy's
bounded scalar minimiser around the best line, each evaluation an exact path integral with
``steps`` points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from gaits.mechanics.connection import body_velocity, diagonal_lines, shape_grid
from gaits.mechanics.integrate import integrate
from gaits.mechanics.kinematics import TWO_PI, Body

SCAN_GRID = 48
PATH_STEPS = 240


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
                      amp_body: float | None = None, start: float = 0.0) -> PathResult:
    """Exact displacement per cycle along phase_b = phase_c + phase_offset (midpoint steps)."""
    h = TWO_PI / steps
    pc = start + (np.arange(steps) + 0.5) * h
    sol = body_velocity(body, D, phi, pc, pc + phase_offset, 1.0, 1.0, amp_body)
    return PathResult(integrate(sol.xi, h), sol.all_converged, float(sol.residual.max()), steps)


@dataclass(frozen=True)
class Scan:
    phase_offsets: np.ndarray  # (m,)
    displacement: np.ndarray  # (m, 3)
    converged: bool


def scan_phase_offsets(body: Body, D: float, phi: float, m: int = SCAN_GRID,
                       amp_body: float | None = None) -> Scan:
    """Displacement per cycle of the m lines phase_offset = 2 pi k / m, from one m x m solve."""
    pc, pb = shape_grid(m)
    sol = body_velocity(body, D, phi, pc.ravel(), pb.ravel(), 1.0, 1.0, amp_body)
    xi = diagonal_lines(sol.xi.reshape(m, m, 3))  # (k, i, 3): line k, point i along it
    return Scan(np.arange(m) * (TWO_PI / m), integrate(xi, TWO_PI / m), sol.all_converged)


@dataclass(frozen=True)
class Optimum:
    phase_offset: float  # rad, wrapped to (-pi, pi]
    path: PathResult
    scan: Scan
    evaluations: int

    @property
    def source(self) -> str:
        return (f"gm: scan of {self.scan.phase_offsets.size} lines phase_b = phase_c + phi_0 on the torus, "
                f"refined by scipy minimize_scalar (bounded, {self.evaluations} path integrals of "
                f"{self.path.steps} steps); maximises predicted travel per cycle")


def wrap(angle: float) -> float:
    """To (-pi, pi]."""
    a = float(np.mod(angle + np.pi, TWO_PI) - np.pi)
    return np.pi if a == -np.pi else a


def optimal_phase_offset(body: Body, D: float, phi: float, m: int = SCAN_GRID, steps: int = PATH_STEPS,
                         xtol: float = 2e-3) -> Optimum:
    """phi_0 maximising travel per cycle: scan on the torus, then a bounded scipy refinement."""
    scan = scan_phase_offsets(body, D, phi, m)
    k = int(np.argmax(travel(body, scan.displacement)))
    h = TWO_PI / m
    best = {}

    def negative_travel(phi0: float) -> float:
        res = path_displacement(body, D, phi, phi0, steps)
        best[phi0] = res
        return -float(travel(body, res.displacement))

    centre = scan.phase_offsets[k]
    out = minimize_scalar(negative_travel, bounds=(centre - h, centre + h), method="bounded",
                          options={"xatol": xtol})
    phi0 = float(out.x)
    path = best.get(phi0) or path_displacement(body, D, phi, phi0, steps)
    return Optimum(phase_offset=wrap(phi0), path=path, scan=scan, evaluations=int(out.nfev))
