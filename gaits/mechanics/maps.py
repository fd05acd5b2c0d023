"""The paper's Fig. 5 for one robot: static stability and BL/cycle over D x Phi_lat.

Per cell: static stability (legged robots with a straight back, the sidewinder with its gm
undulation, as in the paper's figure), BL/cycle with a straight back, and BL/cycle with gm
coordination (the optimum over body coordination, no undulation included: never below the
straight back; ``gm_undulates`` says which it chose, ``phase_offset_gm`` is the best undulating
offset either way). ``idealised`` marks cells the robot's mechanism cannot walk (coupled pairs at
D != 0.5): the model's ideal independent legs. Cells are independent; ``jobs`` > 1 spreads them
over local processes, ``scheduler`` over a Dask cluster (``executors``); every cell is
deterministic, so a map is reproducible to the bit wherever it runs.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from typing import Callable, TextIO

import numpy as np

from gaitrun.gaits.mechanics.executors import results, sweep_executor
from gaitrun.gaits.mechanics.heap import keep_freed_memory
from gaitrun.gaits.mechanics.kinematics import Body
from gaitrun.gaits.mechanics.optimize import YAW_TOLERANCE, optimal_phase_offset, travel
from gaitrun.gaits.mechanics.predict import stability
from gaitrun.robots.description import Robot

D_RANGE = (0.45, 0.95)
COLUMNS = ("D", "phi", "stability", "bl_straight", "bl_gm", "phase_offset_gm", "yaw_gm", "clamped", "aliased",
           "gm_undulates", "idealised")
FIELDS = len(COLUMNS)  # per cell: the columns after D and phi (len - 2), then unstable and converged (2)


@dataclass(frozen=True)
class MapResult:
    robot: str
    D: np.ndarray  # (nd,)
    phi: np.ndarray  # (np,)
    stability: np.ndarray  # (nd, np) fraction of the cycle
    unstable: np.ndarray  # (nd, np) bool: some instant has one side all in swing
    bl_straight: np.ndarray
    bl_gm: np.ndarray
    phase_offset_gm: np.ndarray  # rad
    converged: np.ndarray  # (nd, np) bool
    seconds: float
    yaw_gm: np.ndarray | None = None  # (nd, np) rad per cycle of the gm gait
    clamped: np.ndarray | None = None  # (nd, np) bool: the body wave exceeds its joints' limits (clipped)
    aliased: np.ndarray | None = None  # (nd, np) bool: sidewinder Phi_lat > 0.5 (spatial frequency 1 - Phi_lat)
    gm_undulates: np.ndarray | None = None  # (nd, np) bool: gm's optimum has a body wave (else a straight back)
    idealised: np.ndarray | None = None  # (nd, np) bool: a gait the robot's mechanism cannot make (ideal legs)

    def rows(self):
        for i, d in enumerate(self.D):
            for j, p in enumerate(self.phi):
                yield (float(d), float(p), float(self.stability[i, j]), float(self.bl_straight[i, j]),
                       float(self.bl_gm[i, j]), float(self.phase_offset_gm[i, j]), float(self.yaw_gm[i, j]),
                       int(self.clamped[i, j]), int(self.aliased[i, j]), int(self.gm_undulates[i, j]),
                       int(self.idealised[i, j]))

    def to_pandas(self):
        """One row per cell, the columns of ``gaitrun map``'s CSV (:data:`COLUMNS`; docs/api.md)."""
        from gaitrun.optional import pandas

        return pandas("MapResult.to_pandas()").DataFrame(list(self.rows()), columns=list(COLUMNS))

    def notes(self) -> list[str]:
        """What the cells' numbers stand for where the wave was not the one requested."""
        out = []
        if self.clamped.any():
            out.append(f"{int(self.clamped.sum())} cells (Phi_lat {_span(self.phi[self.clamped.any(axis=0)])}) ask for a "
                       f"body wave beyond the joints' limits: modelled clipped to the limits, as run --allow-clamp does")
        flat = ~self.gm_undulates
        if flat.any():
            out.append(f"{int(flat.sum())} cells: a straight back travels further than any body-leg phase offset, "
                       f"so gm chose no undulation there (bl_gm = bl_straight; gm_undulates 0)")
        if self.idealised.any():
            out.append(f"{int(self.idealised.sum())} cells (D != 0.5) are gaits {self.robot}'s coupled pairs cannot "
                       f"make: idealised model of independent legs (idealised 1)")
        turning = self.gm_undulates & (np.abs(self.yaw_gm) > YAW_TOLERANCE)
        if turning.any():
            out.append(f"{int(turning.sum())} cells: no phase offset in the scan goes straight; gm's gait there "
                       f"turns (yaw_gm)")
        if self.aliased.any():
            out.append(f"{int(self.aliased.sum())} cells (Phi_lat > 0.5) are aliased: the wave of spatial frequency "
                       f"1 - Phi_lat travelling the other way, with its amplitude rule")
        return out


def _span(values: np.ndarray) -> str:
    return f"{values.min():g}..{values.max():g}" if values.size else "none"


def grid(n: int, d_range=D_RANGE) -> tuple[np.ndarray, np.ndarray]:
    """D from d_range (inclusive), Phi_lat = k / n for k = 0..n-1."""
    return np.linspace(d_range[0], d_range[1], n), np.arange(n) / n


def cell(body: Body, D: float, phi: float, coupled: bool = False) -> tuple:
    """(stability, unstable, bl_straight, bl_gm, phase_offset_gm, converged, yaw_gm, clamped,
    aliased, gm_undulates, idealised) for one gait."""
    opt = optimal_phase_offset(body, D, phi)
    straight = opt.straight_back
    if body.legged:
        frac, unstable = stability(body, D, phi, 0.0, amp_body=0.0)
    else:
        frac, unstable = stability(body, D, phi, opt.phase_offset, amp_body=None if opt.undulating else 0.0)
    bl = body.body_length
    return (frac, unstable, float(travel(body, straight.displacement) / bl),
            float(travel(body, opt.path.displacement) / bl), opt.phase_offset,
            straight.converged and opt.path.converged and (opt.scan is None or opt.scan.converged),
            opt.yaw_per_cycle,
            abs(body.body_amplitude(phi)) > min(-body.wave_limits[0], body.wave_limits[1]),
            not body.legged and phi > 0.5, opt.undulating, coupled and abs(D - 0.5) > 1e-9)


CHUNK = 2  # cells per task: few enough to spread a small map over the workers


def _task(body: Body, coupled: bool, items: list[tuple[int, int, float, float]]) -> list[tuple[int, int, tuple]]:
    """Cells (i, j, D, phi) of one task, computed from the Body given (workers read no files), in a
    process that keeps its freed work arrays (``heap``)."""
    keep_freed_memory()
    return [(i, j, cell(body, D, phi, coupled)) for i, j, D, phi in items]


def compute_map(robot: Robot, n: int = 21, jobs: int = 1, d_range=D_RANGE,
                progress: Callable[[int, int], None] | None = None, scheduler: str | None = None) -> MapResult:
    """All cells of an n x n grid on ``jobs`` local processes, or on the Dask cluster whose scheduler is at
    ``scheduler`` (``executors.cell_executor``); ``progress(done, total)`` is called as cells finish."""
    t0 = time.perf_counter()
    Ds, phis = grid(n, d_range)
    items = [(i, j, float(d), float(p)) for i, d in enumerate(Ds) for j, p in enumerate(phis)]
    out = np.zeros((FIELDS, n, n))
    body = Body.from_robot(robot)
    tasks = [(body, robot.coupled, items[k:k + CHUNK]) for k in range(0, len(items), CHUNK)]
    done = 0
    with sweep_executor(jobs, scheduler) as executor:  # Ctrl-C or an error stops the workers at once
        for cells_done in results(executor, _task, tasks):
            for i, j, values in cells_done:
                out[:, i, j] = values
                done += 1
                if progress is not None:
                    progress(done, len(items))
    return MapResult(robot=robot.name, D=Ds, phi=phis, stability=out[0], unstable=out[1].astype(bool),
                     bl_straight=out[2], bl_gm=out[3], phase_offset_gm=out[4], converged=out[5].astype(bool),
                     seconds=time.perf_counter() - t0, yaw_gm=out[6], clamped=out[7].astype(bool),
                     aliased=out[8].astype(bool), gm_undulates=out[9].astype(bool),
                     idealised=out[10].astype(bool))


def write_csv(result: MapResult, fh: TextIO) -> None:
    """Header (COLUMNS) + one row per cell, to an open text file (newline="")."""
    w = csv.writer(fh)
    w.writerow(COLUMNS)
    for row in result.rows():
        w.writerow([f"{v:.6g}" for v in row])
