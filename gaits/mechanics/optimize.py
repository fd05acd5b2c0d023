"""gm: the optimum over body coordination. The body-leg phase offset phi_0 maximising travel per
cycle along phase_b = phase_c + phi_0 among offsets that go straight (|net yaw per cycle| <=
YAW_TOLERANCE), or no undulation at all when a straight back travels further (gm is never worse
than ``none``) or the robot has no body wave.

Scan: one batched solve of xi(Phi, (1, 1)) on an m x m torus grid gives, for every one of the m
lines phase_b = phase_c + 2 pi k / m, the exact body velocity at m points along it, hence the
displacement per cycle of every line at once (product of exponentials). Candidates: the straight
lines and the yaw's zero crossings between neighbouring lines, anywhere in the scan. Refine: exact
path integrals (``steps`` points) of 9 offsets spanning the best candidate's neighbours (plus the
yaw's zero crossings among them), in one batched solve; the vertex of the parabola through the
best three is evaluated exactly and kept if it is better; should that refinement hold nothing
straight, every candidate is evaluated exactly and the best straight one refined. Ties: the
sidewinder's mirror-image gaits (phi_0, phi_0 + pi) are reported with phi_0 in [-pi/2, pi/2);
other equal scores go to the smallest |phi_0|: the answer is reproducible to the bit. (A
sequential scipy.optimize.minimize_scalar refinement of the same scan gave the same BL/cycle to
five digits and phi_0 within 0.025 rad, the maxima being flat, for 40 % more time in total;
benchmarks/README.md.) The solves start from neighbouring shapes' answers: the scan from a
half-size grid's, the refinement from the scan's (bilinear on the torus); the answers are the
same balances (to the solver's tolerance), reached in fewer iterations.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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
PATH_CACHE_SIZE = 1024  # path integrals kept (a campaign's model curves: ~40 per (D, body mode); ~90 kB)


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
    solver starts from the body velocities of ``scan`` (same gait), interpolated, when given.
    Without ``scan`` the result is kept (a bounded LRU cache keyed on every argument, the frozen
    Body's every field included; its displacement is read-only): a campaign's model curves, its
    fit and a notebook's repeated predictions solve each path once."""
    if scan is None:
        return _kept_path(body, float(D), float(phi), float(phase_offset), int(steps),
                          None if amp_body is None else float(amp_body), float(start))
    return _path(body, D, phi, phase_offset, steps, amp_body, start, scan)


@lru_cache(maxsize=PATH_CACHE_SIZE)
def _kept_path(body: Body, D: float, phi: float, phase_offset: float, steps: int, amp_body: float | None,
               start: float) -> PathResult:
    path = _path(body, D, phi, phase_offset, steps, amp_body, start, None)
    path.displacement.setflags(write=False)
    return path


def _path(body: Body, D: float, phi: float, phase_offset: float, steps: int, amp_body: float | None,
          start: float, scan: "Scan | None") -> PathResult:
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
    """gm's choice for a gait: the best body-leg phase offset, or no undulation at all when a
    straight back does better (or the robot cannot bend)."""

    phase_offset: float  # rad, wrapped to (-pi, pi]: the best undulating gait's (0 when there is none)
    path: PathResult  # the chosen gait's: the undulating one, or the straight back when undulating is False
    scan: Scan | None  # None when the robot has no body wave to scan
    evaluations: int
    yaw_tolerance: float = YAW_TOLERANCE  # rad per cycle
    straight: bool = True  # the chosen gait turns at most yaw_tolerance per cycle
    undulating: bool = True  # False: gm chose no body wave (a straight back)
    straight_back: PathResult | None = None  # the straight back's path, against which gm chose
    wave_path: PathResult | None = None  # the best undulating gait's path (None: the robot cannot bend)
    body_length: float = 1.0  # m, for the BL/cycle in the source text
    legged: bool = True

    @property
    def yaw_per_cycle(self) -> float:
        return float(self.path.displacement[2])

    def _bl(self, path: PathResult) -> float:
        d = path.displacement
        return float((d[0] if self.legged else np.hypot(d[0], d[1])) / self.body_length)

    @property
    def source(self) -> str:
        if self.wave_path is None:
            return "gm: the robot has no body joints, so no body wave: a straight back"
        head = (f"gm: scan of {self.scan.phase_offsets.size} lines phase_b = phase_c + phi_0 on the torus, "
                f"refined by {self.evaluations} exact path integrals of {self.path.steps} steps; ")
        if not self.undulating:
            return head + (f"a straight back ({self._bl(self.path):.4f} BL/cycle) beats the best phase offset "
                           f"(phi_0 {self.phase_offset:+.3f} rad, {self._bl(self.wave_path):.4f} BL/cycle"
                           f"{'' if _is_straight(self.wave_path, self.yaw_tolerance) else ', turning'}): "
                           f"no undulation")
        if self.straight:
            return head + (f"maximises predicted travel per cycle among offsets with |net yaw| <= "
                           f"{self.yaw_tolerance:g} rad/cycle, and beats a straight back")
        return head + (f"no offset turns less than {self.yaw_tolerance:g} rad/cycle: the straightest one is used "
                       f"(|yaw| {abs(self.yaw_per_cycle):.3g} rad/cycle; the robot walks a circle)")


def _is_straight(path: PathResult, yaw_tolerance: float) -> bool:
    return bool(abs(path.displacement[2]) <= yaw_tolerance)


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
    """gm's optimum over body coordination: the phi_0 maximising travel per cycle among offsets whose
    |net yaw per cycle| <= yaw_tolerance (a gait turning theta per cycle walks a circle: no long-run
    progress), or no undulation when a straight back travels further (or the robot has no body
    wave). Without any straight offset in the whole scan (lines and the yaw's zero crossings between
    them), the offset turning least is used (``Optimum.straight`` False, and its source says so).
    Ties are broken by a stated rule (:func:`_pick`, :func:`mirror_offset`): the answer is
    reproducible to the bit."""
    back = path_displacement(body, D, phi, 0.0, steps, amp_body=0.0)
    common = dict(yaw_tolerance=yaw_tolerance, straight_back=back, body_length=body.body_length,
                  legged=body.legged)
    if body.legged and body.body_amplitude(phi) == 0.0:
        return Optimum(0.0, back, None, 1, straight=_is_straight(back, yaw_tolerance), undulating=False, **common)
    scan = scan_phase_offsets(body, D, phi, m)
    phi0, wave, evaluations = _best_offset(body, D, phi, scan, steps, points, yaw_tolerance)
    keys = _score(body, np.stack([wave.displacement, back.displacement]), yaw_tolerance,
                  _is_straight(wave, yaw_tolerance) or _is_straight(back, yaw_tolerance))
    # A tie goes to the simpler gait, the straight back; but a straight back that does not move
    # forward (the sidewinder's, exactly 0) is no gait: it never displaces a turning wave.
    undulating = bool(keys[0] > keys[1]) or travel(body, back.displacement) <= 0
    chosen = wave if undulating else back
    return Optimum(phase_offset=wrap(phi0), path=chosen, scan=scan, evaluations=evaluations + 1,
                   straight=_is_straight(chosen, yaw_tolerance), undulating=undulating, wave_path=wave, **common)


def mirror_offset(body: Body) -> float | None:
    """The shift of phi_0 that mirrors a gait, if the body has one: the sidewinder's gaits phi_0 and
    phi_0 + pi are mirror images (travel equal, y and yaw negated; its wave limits symmetric). A
    legged robot's mirror (left and right legs swapped, the body wave negated) is the same line
    half a cycle later, so its lines have no mirror partner."""
    lo, hi = body.wave_limits
    return None if body.legged or lo != -hi else float(np.pi)


def canonical(body: Body, offsets: np.ndarray) -> np.ndarray:
    """Each offset, or its mirror image's: the one with phi_0 in [-pi/2, pi/2) (the tie rule for
    mirror-image optima); offsets unchanged for a body without a mirror."""
    offsets = np.asarray(offsets, dtype=float)
    if mirror_offset(body) is None:
        return offsets
    w = np.mod(offsets + np.pi / 2, TWO_PI) - np.pi / 2  # in [-pi/2, 3 pi/2)
    return np.where(w >= np.pi / 2, w - np.pi, w)


def _best_offset(body: Body, D: float, phi: float, scan: Scan, steps: int, points: int,
                 yaw_tolerance: float) -> tuple[float, PathResult, int]:
    """(phi_0, its path, exact path integrals used): the best straight offset anywhere in the scan,
    else the straightest. Candidates: straight scan lines and the yaw's zero crossings between
    neighbouring lines, best estimated travel first; the best one is refined by ``points`` exact
    offsets over its neighbouring lines (plus the yaw's zero crossings among them) and a
    parabolic vertex. Should no refined offset be straight, every candidate is evaluated exactly
    and the best straight one refined."""
    h = TWO_PI / scan.phase_offsets.size
    centres, est = _candidates(body, scan, yaw_tolerance)
    evaluations = 0
    if centres.size:
        order = _ranking(centres, est)
        offsets, disp, converged, n = _refine(body, D, phi, centres[order[0]], h, points, steps, scan, yaw_tolerance)
        evaluations += n
        if not (np.abs(disp[:, 2]) <= yaw_tolerance).any() and centres.size > 1:
            exact, ok = offsets_displacement(body, D, phi, centres, steps, scan=scan)
            evaluations += centres.size
            good = np.abs(exact[:, 2]) <= yaw_tolerance
            if good.any():
                k = _pick(centres, np.where(good, travel(body, exact), -np.inf))
                offsets, disp, converged, n = _refine(body, D, phi, centres[k], h, points, steps, scan, yaw_tolerance)
                evaluations += n
    else:  # nothing in the scan goes straight: refine around the straightest line
        k = _pick(scan.phase_offsets, -np.abs(scan.displacement[:, 2]))
        offsets, disp, converged, n = _refine(body, D, phi, scan.phase_offsets[k], h, points, steps, scan,
                                              yaw_tolerance)
        evaluations += n
    straight = bool((np.abs(disp[:, 2]) <= yaw_tolerance).any())
    score = _score(body, disp, yaw_tolerance, straight)
    j = _pick(offsets, score)
    best, phi0 = PathResult(disp[j], converged, 0.0, steps), float(offsets[j])
    if 0 < j < points - 1 and np.isfinite(score[j - 1: j + 2]).all():
        y0, y1, y2 = score[j - 1], score[j], score[j + 1]
        curv = y0 - 2 * y1 + y2
        if curv < 0:
            vertex = float(offsets[j] + 0.5 * (y0 - y2) / curv * (offsets[1] - offsets[0]))
            cand = path_displacement(body, D, phi, vertex, steps, scan=scan)
            evaluations += 1
            if _score(body, cand.displacement[None], yaw_tolerance, straight)[0] > score[j]:
                best, phi0 = cand, vertex
    mirrored = float(canonical(body, np.array([phi0]))[0])
    if mirrored != phi0:  # the refinement left the half-circle: report the mirror image (computed)
        best, phi0 = path_displacement(body, D, phi, mirrored, steps, scan=scan), mirrored
        evaluations += 1
    return phi0, best, evaluations


def _candidates(body: Body, scan: Scan, yaw_tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """(offsets, estimated travel) where the scan says a gait goes straight: its straight lines, and
    the yaw's zero crossings between neighbouring lines (linear interpolation), in canonical form."""
    h = TWO_PI / scan.phase_offsets.size
    yaw, trav = scan.displacement[:, 2], travel(body, scan.displacement)
    ok = np.abs(yaw) <= yaw_tolerance
    yaw1, trav1, ok1 = np.roll(yaw, -1), np.roll(trav, -1), np.roll(ok, -1)
    cross = (np.sign(yaw) != np.sign(yaw1)) & ~ok & ~ok1
    t = yaw[cross] / (yaw[cross] - yaw1[cross])
    offsets = np.concatenate([scan.phase_offsets[ok], scan.phase_offsets[cross] + t * h])
    est = np.concatenate([trav[ok], trav[cross] + t * (trav1[cross] - trav[cross])])
    return canonical(body, offsets), est


def _refine(body: Body, D: float, phi: float, centre: float, h: float, points: int, steps: int, scan: Scan,
            yaw_tolerance: float) -> tuple[np.ndarray, np.ndarray, bool, int]:
    """Exact displacement of ``points`` offsets over centre +- h, then of the yaw's zero crossings
    between neighbours neither of which is straight (appended after the evenly spaced points)."""
    offsets = centre + np.linspace(-h, h, points)
    disp, converged = offsets_displacement(body, D, phi, offsets, steps, scan=scan)
    yaw = disp[:, 2]
    cross = (np.sign(yaw[:-1]) != np.sign(yaw[1:])) & (np.abs(yaw[:-1]) > yaw_tolerance) \
        & (np.abs(yaw[1:]) > yaw_tolerance)
    if not cross.any():
        return offsets, disp, converged, points
    i = np.flatnonzero(cross)
    roots = offsets[i] + yaw[i] / (yaw[i] - yaw[i + 1]) * (offsets[1] - offsets[0])
    more, ok = offsets_displacement(body, D, phi, roots, steps, scan=scan)
    return np.concatenate([offsets, roots]), np.concatenate([disp, more]), converged and ok, points + roots.size


TIE = 1e-9  # relative: scores this close to the best are equal (solver tolerance is far coarser)


def _ranking(offsets: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Indices best first; equal scores (within TIE) ordered by :func:`_tie_key`."""
    top = np.max(score)
    q = np.round(score / (TIE * max(abs(top), 1e-300))) if np.isfinite(top) else score
    w = np.array([wrap(o) for o in offsets])
    return np.lexsort((-w, np.abs(w), -q))


def _pick(offsets: np.ndarray, score: np.ndarray) -> int:
    """The best score's index. Ties (within TIE of the best) go to the smallest |phi_0| (wrapped to
    (-pi, pi]), then to the positive one: a stated rule, not the order of evaluation."""
    top = np.max(score)
    if not np.isfinite(top):
        return int(np.argmax(score))
    tied = np.flatnonzero(score >= top - TIE * max(abs(top), 1e-300))
    w = np.array([wrap(o) for o in offsets[tied]])
    return int(tied[np.lexsort((-w, np.abs(w)))[0]])


def _score(body: Body, disp: np.ndarray, yaw_tolerance: float, straight: bool) -> np.ndarray:
    """What gm maximises: travel where |yaw| <= tolerance (else -inf); without any such offset, -|yaw|."""
    yaw = np.abs(disp[..., 2])
    if not straight:
        return -yaw
    return np.where(yaw <= yaw_tolerance, travel(body, disp), -np.inf)
