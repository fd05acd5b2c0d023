"""The ground model's free parameter fitted to a campaign's measured BL/cycle and yaw
(``gaitrun campaign fit-model DIR``, after ``campaign analyze``).

Free parameters (:data:`FREE`): with anisotropic Coulomb friction only ratios matter to the
quasi-static model, and the one the findings hinge on is the lateral ratio r = mu_lateral /
mu_forward (mu_backward keeps its ratio to mu_forward); on granular ground (RFT) scaling every
coefficient scales every force and moves nothing, but the share of the weight on the belly
(``belly_load_fraction``) is free. Isotropic Coulomb has none (mu cancels): fit-model says so
instead of fitting noise.

Fit: each analysed trial's gait is modelled as it was run (D, Phi_lat, its recorded phi_0 or
a straight back) at ``GRID`` values of the parameter and interpolated (cubic; in log r for the
ratio); the value minimises sum_trials ((BL_model - BL_mean) / se_BL)^2 + ((yaw_model -
yaw_mean) / se_yaw)^2 (se: the trial's standard error over its cycles, floored). Uncertainty:
bootstrap over cycles (each trial's cycles resampled with replacement, refitted; the sd of the
refits). Validation: leave-one-trial-out prediction error of BL/cycle with the robot file's
value and with the value fitted to the other trials.

The model's cells (one gait on one ground: :func:`gait_travel`) are independent; the fit's table
and the suggestion's candidates run them on the executor given (``gaits.mechanics.executors``:
local processes or a Dask cluster, as ``map``'s), filed by key, so the result is the same to the
bit wherever they ran.
"""

from __future__ import annotations

import csv
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar

from gaitrun.errors import GaitrunError
from gaitrun.gaits.mechanics.executors import InlineExecutor, results_by_key
from gaitrun.gaits.mechanics.gm_coordination import gait_body
from gaitrun.gaits.mechanics.heap import keep_freed_memory
from gaitrun.gaits.mechanics.kinematics import Body
from gaitrun.gaits.mechanics.optimize import path_displacement, travel
from gaitrun.robots.description import GroundModel, Robot
from gaitrun.robots.ground_overlay import with_ground_params
from gaitrun.tracking.campaign_analysis import CYCLES_CSV

GRID = 15
BOOTSTRAP = 200
SE_FLOOR_BL, SE_FLOOR_YAW = 0.002, 0.002  # BL/cycle, rad/cycle: below this a trial's scatter is not trusted


@dataclass(frozen=True)
class FreeParameter:
    """A ground parameter fit-model fits: its name, the range searched, how it is read and set."""

    name: str
    lo: float
    hi: float
    log: bool  # searched and interpolated in log

    def value(self, robot: Robot) -> float:
        p = robot.ground.params
        if self.name == "mu_lateral / mu_forward":
            return float(p["mu_lateral"]) / float(p["mu_forward"])
        return float(p[self.name])

    def params(self, robot: Robot, value: float) -> dict[str, float]:
        """The robot's ground parameters with this one set to ``value``."""
        p = {k: float(v) for k, v in robot.ground.params.items()}
        if self.name == "mu_lateral / mu_forward":
            p["mu_lateral"] = float(value) * p["mu_forward"]
        else:
            p[self.name] = float(value)
        return p

    def robot_with(self, robot: Robot, value: float) -> Robot:
        return with_ground_params(robot, self.params(robot, value))

    def x(self, value):
        """The coordinate the fit works in."""
        return np.log(value) if self.log else np.asarray(value, dtype=float)

    def grid(self) -> np.ndarray:
        return np.geomspace(self.lo, self.hi, GRID) if self.log else np.linspace(self.lo, self.hi, GRID)


FREE = {GroundModel.ANISOTROPIC_COULOMB: FreeParameter("mu_lateral / mu_forward", 0.5, 6.0, True),
        GroundModel.GRANULAR_RFT: FreeParameter("belly_load_fraction", 0.0, 0.8, False)}


@dataclass(frozen=True)
class TrialData:
    """One analysed trial: its gait as run and its cycles' BL and yaw (rad)."""

    trial: int
    D: float
    phi: float
    phase_offset: float | None  # None: a straight back
    bl: np.ndarray
    yaw: np.ndarray

    @property
    def key(self) -> tuple:
        return (self.D, self.phi, self.phase_offset)


@dataclass
class FitResult:
    robot: str
    parameter: str
    start: float  # the robot file's value
    value: float
    sd: float  # bootstrap sd
    interval: tuple[float, float]  # bootstrap 16th..84th percentiles
    loto_before: float  # RMS BL/cycle error, leave one trial out, robot file's value
    loto_after: float  # the same with the value fitted to the other trials
    trials: int
    cycles: int
    at_edge: bool
    params: dict[str, float] = field(default_factory=dict)  # the fitted ground parameters

    def as_json(self) -> dict:
        return {"robot": self.robot, "parameter": self.parameter, "start": self.start, "fitted": self.value,
                "sd": self.sd, "interval_16_84": list(self.interval), "loto_rms_bl_before": self.loto_before,
                "loto_rms_bl_after": self.loto_after, "trials": self.trials, "cycles": self.cycles,
                "at_edge": self.at_edge, "params": self.params}


def free_parameter(robot: Robot) -> FreeParameter:
    """The free parameter fit-model fits for the robot's ground model, or a one-line error why none."""
    if robot.ground.model in FREE:
        return FREE[robot.ground.model]
    raise GaitrunError(f"{robot.name}: nothing to fit: isotropic Coulomb friction has no free parameter (mu "
                       f"cancels from the balance); fit-model fits the friction ratio of anisotropic_coulomb "
                       f"robots and the belly's share of granular_rft ones")


def read_trials(analysis: Path) -> list[TrialData]:
    """The analysed trials of ``campaign analyze``'s results.csv and cycles.csv (one-line errors)."""
    results, cycles = analysis / "results.csv", analysis / CYCLES_CSV
    for f in (results, cycles):
        if not f.is_file():
            raise GaitrunError(f"{f}: not found; run `gaitrun campaign analyze DIR --takes TAKES` first")
    per_cycle: dict[int, list[tuple[float, float]]] = {}
    with open(cycles, newline="") as fh:
        for row in csv.DictReader(fh):
            per_cycle.setdefault(int(row["trial"]), []).append((float(row["bl"]), np.radians(float(row["yaw_deg"]))))
    out = []
    with open(results, newline="") as fh:
        for row in csv.DictReader(fh):
            if row.get("kind") != "trial" or int(row["trial"]) not in per_cycle:
                continue
            c = np.array(per_cycle[int(row["trial"])])
            if len(c) < 2:
                continue
            off = None if row["body"] == "none" or row["phase_offset"] == "" else float(row["phase_offset"])
            out.append(TrialData(int(row["trial"]), float(row["D"]), float(row["phi"]), off, c[:, 0], c[:, 1]))
    if len(out) < 2:
        raise GaitrunError(f"{analysis}: {len(out)} analysed trial(s) with at least 2 cycles; fit-model needs 2 or "
                           f"more (run more trials, then `campaign analyze` again)")
    return out


def gait_travel(body: Body, D: float, phi: float, phase_offset: float | None) -> tuple[float, float]:
    """(BL/cycle, yaw per cycle) the model gives the gait run on ``body`` (``phase_offset`` None: a
    straight back): one cell of the fit's and the suggestion's sweeps, computed in a process that
    keeps its freed work arrays (``heap``), as a map's cells are."""
    keep_freed_memory()
    d = path_displacement(body, D, phi, phase_offset or 0.0,
                          amp_body=0.0 if phase_offset is None else None).displacement
    return float(travel(body, d) / body.body_length), float(d[2])


def model_table(robot: Robot, trials: list[TrialData], free: FreeParameter, values: np.ndarray,
                executor: Executor | None = None) -> dict[tuple, np.ndarray]:
    """Per distinct gait: the model's (BL/cycle, yaw per cycle) at each value, (len(values), 2); the
    cells on ``executor`` (default: this process)."""
    robots = [free.robot_with(robot, v) for v in values]
    gaits = list(dict.fromkeys(t.key for t in trials))
    cells = {(key, k): (gait_body(r, key[1]), key[0], key[1], key[2]) for key in gaits for k, r in enumerate(robots)}
    done = results_by_key(executor or InlineExecutor(), gait_travel, cells)
    return {key: np.array([done[key, k] for k in range(len(robots))]) for key in gaits}


@dataclass(frozen=True)
class _Model:
    """The interpolated model: (BL, yaw) of each gait as a function of the parameter, every gait in
    one spline (one evaluation answers all of them: the bootstrap's refits evaluate it ~10^4 times)."""

    spline: CubicSpline  # values (gaits, 2) against the parameter's coordinate
    column: dict[tuple, int]  # gait key -> its row in the spline's values
    free: FreeParameter

    @classmethod
    def build(cls, table: dict, free: FreeParameter, values: np.ndarray) -> "_Model":
        keys = list(table)
        return cls(CubicSpline(free.x(values), np.stack([table[k] for k in keys], axis=1), axis=0),
                   {k: i for i, k in enumerate(keys)}, free)

    def __call__(self, key: tuple, value: float) -> np.ndarray:
        return self.spline(self.free.x(value))[self.column[key]]

    def trials(self, columns: np.ndarray, value: float) -> np.ndarray:
        """(BL, yaw) of the trials whose gaits are ``columns`` (from :meth:`columns_of`), (k, 2)."""
        return self.spline(self.free.x(value))[columns]

    def columns_of(self, trials: list[TrialData]) -> np.ndarray:
        return np.array([self.column[t.key] for t in trials])


def _fit(model: _Model, trials: list[TrialData], means: np.ndarray, se: np.ndarray) -> float:
    """The least-squares value for trial means (k, 2) and standard errors (k, 2)."""
    free = model.free
    columns = model.columns_of(trials)

    def cost(x: float) -> float:
        v = float(np.exp(x)) if free.log else float(x)
        return float((((model.trials(columns, v) - means) / se) ** 2).sum())

    grid = np.linspace(float(free.x(free.lo)), float(free.x(free.hi)), 60)
    k = int(np.argmin([cost(g) for g in grid]))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
    return float(np.exp(res.x)) if free.log else float(res.x)


def _stats(trials: list[TrialData], idx: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    means, se = [], []
    for i, t in enumerate(trials):
        bl, yaw = (t.bl, t.yaw) if idx is None else (t.bl[idx[i]], t.yaw[idx[i]])
        means.append((bl.mean(), yaw.mean()))
        n = len(t.bl)
        se.append((max(t.bl.std(ddof=1) / np.sqrt(n), SE_FLOOR_BL), max(t.yaw.std(ddof=1) / np.sqrt(n), SE_FLOOR_YAW)))
    return np.array(means), np.array(se)


def fit_ground(robot: Robot, trials: list[TrialData], bootstrap: int = BOOTSTRAP, seed: int = 0,
               executor: Executor | None = None) -> FitResult:
    """Least-squares value of the free parameter, bootstrap sd over cycles, leave-one-trial-out errors;
    the model's cells on ``executor`` (default: this process)."""
    free = free_parameter(robot)
    values = free.grid()
    model = _Model.build(model_table(robot, trials, free, values, executor), free, values)
    means, se = _stats(trials)
    best = _fit(model, trials, means, se)
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(bootstrap):
        idx = [rng.integers(0, len(t.bl), len(t.bl)) for t in trials]
        m, _s = _stats(trials, idx)
        boots.append(_fit(model, trials, m, se))
    boots = np.array(boots)
    start = free.value(robot)
    err_before, err_after = [], []
    for i, t in enumerate(trials):
        rest = [j for j in range(len(trials)) if j != i]
        v = _fit(model, [trials[j] for j in rest], means[rest], se[rest])
        err_before.append(model(t.key, start)[0] - means[i, 0])
        err_after.append(model(t.key, v)[0] - means[i, 0])
    span = free.hi - free.lo
    edge = best <= free.lo + 1e-3 * span or best >= free.hi - 1e-3 * span
    return FitResult(robot=robot.name, parameter=free.name, start=start, value=best, sd=float(boots.std(ddof=1)),
                     interval=(float(np.percentile(boots, 16)), float(np.percentile(boots, 84))),
                     loto_before=float(np.sqrt(np.mean(np.square(err_before)))),
                     loto_after=float(np.sqrt(np.mean(np.square(err_after)))),
                     trials=len(trials), cycles=int(sum(len(t.bl) for t in trials)), at_edge=bool(edge),
                     params=free.params(robot, best))


@dataclass(frozen=True)
class Suggestion:
    D: float
    phi: float
    body: str  # 'rule' or 'none'
    bl: float  # predicted with the fitted ground
    spread: float  # |BL at the 84th percentile - at the 16th|: how uncertain the prediction is
    why: str


def suggest_gaits(robot: Robot, interval: tuple[float, float], tried: set[tuple], n: int,
                  executor: Executor | None = None) -> list[Suggestion]:
    """The next ``n`` gaits to try on ``robot`` (the fitted ground): half the model's best predicted
    (not yet tried), the rest those whose prediction moves most across the free parameter's
    bootstrap interval (they test the fit); the model's cells on ``executor`` (default: this process)."""
    from gaitrun.gaits import hildebrand as hb

    free = free_parameter(robot)
    robots = [robot, free.robot_with(robot, interval[0]), free.robot_with(robot, interval[1])]

    Ds = (0.5,) if robot.coupled else (0.5, 0.625, 0.75)
    gaits = [(D, float(phi), body) for D in Ds for phi in np.round(np.arange(0.05, 1.0, 0.1), 2)
             for body in ("rule", "none") if (round(D, 6), round(float(phi), 6), body) not in tried]
    offsets = [float(hb.rule_phase_offset(phi)) if body == "rule" else None for _D, phi, body in gaits]
    cells = {(g, k): (gait_body(r, phi), D, phi, off)
             for g, ((D, phi, _body), off) in enumerate(zip(gaits, offsets)) for k, r in enumerate(robots)}
    done = results_by_key(executor or InlineExecutor(), gait_travel, cells)
    cands = []
    for g, gait in enumerate(gaits):
        bl = [done[g, k][0] for k in range(len(robots))]
        cands.append((*gait, bl[0], abs(bl[2] - bl[1])))
    best = sorted(cands, key=lambda c: -c[3])[: (n + 1) // 2]
    rest = sorted((c for c in cands if c not in best), key=lambda c: -c[4])[: n - len(best)]
    return ([Suggestion(*c, why="best predicted with the fitted ground") for c in best]
            + [Suggestion(*c, why="prediction least certain (moves most within the fit's uncertainty)") for c in rest])
