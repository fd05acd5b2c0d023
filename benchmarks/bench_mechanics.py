"""Geometric mechanics: speed figures, the solver against scipy, the Stokes check.

Run: python benchmarks/bench_mechanics.py [--quick] [--only scipy|map|batch|scaling|fit-model] [--baseline REV]
         [--map-python PYTHON ...] [--rounds N] [--figures DIR]
Prints Markdown tables (copied into benchmarks/README.md) and writes the hexapod height-function
figure to DIR (default benchmarks/figures). The solver table runs the previous solver (git show REV,
default BASELINE) beside the current one and a per-shape scipy root in one run; the map table times
`gaitrun map myriapod --grid 21 --jobs 2 --no-plot` with this installation and any other given by
--map-python (alternating; e.g. main's code: a wrapper that runs this interpreter with main's
package first on PYTHONPATH); the scaling table times a smaller map on 1..N local processes and
Dask workers (a LocalCluster: needs the cluster extra); the fit-model table times `campaign fit-model`
with --jobs 1 and 2 on synthetic campaigns. ``--quick`` skips these. The paper's findings are in
bench_findings.py.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np
from scipy.optimize import root

from gaitrun.figures import draw_heightmap
from gaitrun.gaits.mechanics import predict as P
from gaitrun.gaits.mechanics.connection import (
    band_integral,
    diagonal_lines,
    height_functions,
    linearity_gap,
    local_connection,
)
from gaitrun.gaits.mechanics.gm_coordination import body_optimum
from gaitrun.gaits.mechanics.ground import contact_law, force_components
from gaitrun.gaits.mechanics.kinematics import Body, kinematics
from gaitrun.gaits.mechanics.optimize import scan_phase_offsets
from gaitrun.gaits.mechanics.solver import _Problem, solve
from gaitrun.robots import load_robot

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("quadruped", "hexapod", "myriapod", "sidewinder")
FEW = 4  # shapes of the batch that show the solver's fixed cost
BASELINE = "1d309ab"  # main before issue 15's model work (the solver of 7666d68)


def cpu_best_of_each(fns, repeat=3):
    """Best process CPU time of each of ``fns``, called in rounds (one call of each per round)."""
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t = time.process_time()
            fn()
            best[k] = min(best[k], time.process_time() - t)
    return best


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def predict_cli_seconds(robot: str) -> float:
    """Wall time of a fresh `gaitrun predict ROBOT --body gm --json` process (imports included)."""
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gaitrun", "predict", robot, "--D", "0.5", "--phi", "0.1", "--body", "gm",
                    "--json"], check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - t


def solve_costs() -> None:
    print("\n### Force-balance solve cost (4096 random shapes per batch, Phi_dot = (1, 1))\n")
    print("| robot | contacts | law | method | batch time | per shape | max iterations | unconverged |")
    print("|---|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for name in NAMES:
        body = Body.from_robot(load_robot(name))
        pc, pb = rng.uniform(0, 2 * np.pi, 4096), rng.uniform(0, 2 * np.pi, 4096)
        kin = kinematics(body, 0.5, 0.3, pc, pb)
        law = contact_law(body, kin)
        w = kin.shape_velocity(1.0, 1.0)
        sol = solve(kin.r, w, law)
        t = best_of(lambda kin=kin, w=w, law=law: solve(kin.r, w, law), 3)
        print(f"| {name} | {body.n_contacts} | {body.ground_model} | {sol.method} | {t * 1e3:.0f} ms | "
              f"{t / 4096 * 1e6:.1f} µs | {sol.iterations} | {int((~sol.converged).sum())} |")


def previous_solver(rev: str = BASELINE):
    """The solver module as it was at git revision ``rev`` (its source from ``git show``, run against
    today's ground laws, whose functions keep their signatures): the previous kernel, side by side."""
    src = subprocess.run(["git", "show", f"{rev}:gaits/mechanics/solver.py"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    module = types.ModuleType(f"solver_at_{rev}")
    sys.modules[module.__name__] = module  # dataclasses look their module up
    exec(compile(src, f"{rev}:gaits/mechanics/solver.py", "exec"), module.__dict__)
    return module


def plain_balance(r, w, law, i, eps):
    """sum F and sum r x F of shape i from the force law by components (``ground.force_components``),
    with its Jacobian: the per-shape problem scipy solves (shared by no batched kernel)."""
    on = (law.k_forward[i] > 0) | (law.k_backward[i] > 0) | (law.k_n[i] > 0)
    if law.c_t is not None:
        on |= (law.c_t[i] > 0) | (law.c_n[i] > 0)
    rx, ry, wx, wy = r[i, on, 0], r[i, on, 1], w[i, on, 0], w[i, on, 1]
    box = {} if law.c_t is None else {"ct": law.c_t[i, on], "cn": law.c_n[i, on]}
    coeffs = (law.k_forward[i, on], law.k_backward[i, on], law.k_n[i, on], law.axis[i, on, 0], law.axis[i, on, 1])

    def f(x):
        fx, fy, a, b, _, d = force_components(*coeffs, wx + x[0] - x[2] * ry, wy + x[1] + x[2] * rx, eps, True, **box)
        e1, e2 = b * rx - a * ry, d * rx - b * ry  # dF/dxi = [[a, b, e1], [b, d, e2]]
        g = np.array([fx.sum(), fy.sum(), (rx * fy - ry * fx).sum()])
        jac = np.array([[a.sum(), b.sum(), e1.sum()], [b.sum(), d.sum(), e2.sum()],
                        [e1.sum(), e2.sum(), (rx * e2 - ry * e1).sum()]])
        return g, jac

    return f


MAP_BATCHES = (240, 2304)  # the map's solves: a path of PATH_STEPS shapes, the SCAN_GRID x SCAN_GRID scan


def scipy_comparison(n: int = 200, rev: str = BASELINE, batches: tuple[int, ...] = MAP_BATCHES) -> None:
    old = previous_solver(rev)
    print(f"\n### Batched solver, previous ({rev}) and current, vs per-shape scipy.optimize.root ({n} shapes each)\n")
    print("The same shapes, eps and start (the viscous solution); scipy solves the plain per-shape balance "
          "(``ground.force_components``, analytic Jacobian). Times are process CPU, best of 3 rounds (each round "
          "one call of each solver, so drift of the machine's speed reaches all alike). The last columns: "
          f"batches of {' and '.join(map(str, batches))} shapes (the map's path and scan solves), against scipy's "
          f"per-shape time from the {n}; the current "
          f"solver on the first {FEW} shapes alone (its fixed cost: iterations at any batch size), beside the "
          f"time that 50x scipy allows the {n}.\n")
    print("| robot | previous | current | speed-up | scipy lm | scipy / previous | scipy / current | lm converged | "
          "max abs diff xi / max abs xi (lm, previous) | "
          + "".join(f"{b}: previous / current | {b}: scipy / current | " for b in batches)
          + f"current, first {FEW} shapes alone | scipy lm / 50 |")
    print("|---" * (11 + 2 * len(batches)) + "|")
    rng, rng_big = np.random.default_rng(1), np.random.default_rng(2)
    for name in NAMES:
        body = Body.from_robot(load_robot(name))
        pc, pb = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n)
        kin = kinematics(body, 0.5, 0.3, pc, pb)
        law = contact_law(body, kin)
        w = kin.shape_velocity(1.0, 1.0)
        p = _Problem.build(kin.r, w, law)
        eps = 1e-3 * np.where(p.speed > 0, p.speed, 1.0)
        start = p.viscous()
        xs, ok = np.zeros((n, 3)), np.zeros(n, dtype=bool)

        def per_shape(kin=kin, w=w, law=law, eps=eps, start=start, xs=xs, ok=ok, scale=p.scale):
            for i in range(n):
                f = plain_balance(kin.r, w, law, i, eps[i])
                res = root(f, start[i], jac=True, method="lm", options={"xtol": 1e-13, "ftol": 1e-15})
                xs[i] = res.x
                ok[i] = np.abs(f(res.x)[0]).max() < 1e-8 * scale[i]

        # rounds of (previous, current, scipy), so that the machine's drift reaches all three alike
        few_kin = kinematics(body, 0.5, 0.3, pc[:FEW], pb[:FEW])
        few = (few_kin.r, few_kin.shape_velocity(1.0, 1.0), contact_law(body, few_kin))
        t_old, t_new, t_lm, t_few = cpu_best_of_each([lambda kin=kin, w=w, law=law: old.solve(kin.r, w, law),
                                                      lambda kin=kin, w=w, law=law: solve(kin.r, w, law), per_shape,
                                                      lambda few=few: solve(*few)])
        sol, sol_old = solve(kin.r, w, law), old.solve(kin.r, w, law)
        two = ok & (sol.contacts >= 2)  # one contact leaves xi's rotation about it free
        scale = np.abs(sol.xi).max()
        diff = max(np.abs(xs[two] - sol.xi[two]).max(), np.abs(sol_old.xi - sol.xi).max()) / scale
        at_batches = ""
        for size in batches:
            big = kinematics(body, 0.5, 0.3, rng_big.uniform(0, 2 * np.pi, size), rng_big.uniform(0, 2 * np.pi, size))
            big_law, big_w = contact_law(body, big), big.shape_velocity(1.0, 1.0)
            b_old, b_new = cpu_best_of_each([lambda k=big, w=big_w, law=big_law: old.solve(k.r, w, law),
                                             lambda k=big, w=big_w, law=big_law: solve(k.r, w, law)])
            at_batches += f"{b_old * 1e3:.0f} / {b_new * 1e3:.0f} ms | {t_lm / n * size / b_new:.0f}x | "
        print(f"| {name} | {t_old * 1e3:.0f} ms | {t_new * 1e3:.1f} ms | {t_old / t_new:.1f}x | {t_lm * 1e3:.0f} ms | "
              f"{t_lm / t_old:.0f}x | {t_lm / t_new:.0f}x | {ok.sum()}/{n} | {diff:.1e} | "
              f"{at_batches}{t_few * 1e3:.1f} ms | "
              f"{t_lm / 50 * 1e3:.1f} ms |")


def _gaitrun_process(python: str, args: list[str], cwd: Path) -> tuple[float, float]:
    """(wall, CPU of the process and its workers) of `gaitrun ARGS` with the installation of ``python``,
    run from ``cwd`` (so that the source tree does not shadow it)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run([python, "-m", "gaitrun", *args], check=True, capture_output=True, cwd=cwd)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _map_process(python: str, robot: str, grid: int, out: Path, *extra: str) -> tuple[float, float]:
    """`_gaitrun_process` of `gaitrun map ROBOT --grid N --no-plot -o OUT`, run from ``out``."""
    return _gaitrun_process(python, ["map", robot, "--grid", str(grid), "--no-plot", "-o", str(out), *extra], out)


def _spread(values: list[float]) -> str:
    return f"{min(values):.1f} / {float(np.median(values)):.1f} s"


def batch_scaling(robot: str = "myriapod", merged=(1, 3, 9), blocks=(256, 1024), rounds: int = 3) -> None:
    """Would batching more shapes per solve amortise the solver's cost per call? The scan batches
    (SCAN_GRID x SCAN_GRID shapes) of several map cells are solved as one batch (merged), or one
    cell's batch is solved in blocks of fewer shapes: process CPU per shape, best of ``rounds``."""
    from gaitrun.gaits.mechanics.connection import shape_grid
    from gaitrun.gaits.mechanics.ground import ContactLaw
    from gaitrun.gaits.mechanics.optimize import SCAN_GRID

    body = Body.from_robot(load_robot(robot))
    pc, pb = (g.ravel() for g in shape_grid(SCAN_GRID))
    gaits = [(0.45 + 0.05 * (k % 10), (k * 0.07) % 1.0) for k in range(max(merged))]
    kins = [kinematics(body, D, phi, pc, pb) for D, phi in gaits]
    laws = [contact_law(body, k) for k in kins]

    def batch(parts):
        r = np.concatenate([kins[k].r for k in parts])
        w = np.concatenate([kins[k].shape_velocity(1.0, 1.0) for k in parts])
        law = ContactLaw(*(np.concatenate([getattr(laws[k], f) for k in parts]) for f in
                           ("k_forward", "k_backward", "k_n", "axis")), laws[parts[0]].isotropic)
        return r, w, law

    print(f"\n### Solver cost per shape against batch size ({robot}, the map's {SCAN_GRID}x{SCAN_GRID} scan batches, "
          f"viscous start)\n")
    print(f"load average before: {os.getloadavg()[0]:.2f}\n")
    print("| batch | shapes per solve | CPU per shape | relative to one cell's batch |")
    print("|---|---|---|---|")
    one = None
    for m in merged:  # m cells' batches as one; per shape over all of them
        r, w, law = batch(list(range(m)))
        t = cpu_best_of_each([lambda r=r, w=w, law=law: solve(r, w, law)], rounds)[0] / r.shape[0]
        one = one or t
        print(f"| {m} cells merged | {r.shape[0]} | {t * 1e6:.1f} µs | {t / one:.2f} |")
    r, w, law = batch([0])
    for size in blocks:  # one cell's batch in blocks
        def blocked(r=r, w=w, law=law, size=size):
            for a in range(0, r.shape[0], size):
                sl = slice(a, a + size)
                solve(r[sl], w[sl], ContactLaw(law.k_forward[sl], law.k_backward[sl], law.k_n[sl], law.axis[sl],
                                               law.isotropic))
        t = cpu_best_of_each([blocked], rounds)[0] / r.shape[0]
        print(f"| 1 cell in blocks | {size} | {t * 1e6:.1f} µs | {t / one:.2f} |")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def map_timing(pythons: list[str], robot: str = "myriapod", grid: int = 21, jobs: int = 2, rounds: int = 1) -> None:
    """`gaitrun map ROBOT --grid N --jobs K --no-plot` in fresh processes, one per installation given
    (alternating over ``rounds``): wall time and CPU of the command and its workers (user + system),
    min / median over the rounds, and the largest difference of any column of each installation's
    CSV from the first one's."""
    print(f"\n### `gaitrun map {robot} --grid {grid} --jobs {jobs} --no-plot`, {rounds} rounds\n")
    print(f"load average before: {os.getloadavg()[0]:.2f}\n")
    print("| installation | wall min / median | CPU (user + sys) min / median | CPU per cell (min) | "
          "max \\|Δ\\| of any column vs the first (CSV, 6 digits) |")
    print("|---|---|---|---|---|")
    walls: dict[int, list[float]] = {k: [] for k in range(len(pythons))}
    cpus: dict[int, list[float]] = {k: [] for k in range(len(pythons))}
    with tempfile.TemporaryDirectory() as tmp:
        tables = {}
        for _ in range(rounds):
            for k, python in enumerate(pythons):
                out = Path(tmp) / str(k)
                out.mkdir(exist_ok=True)
                wall, cpu = _map_process(python, robot, grid, out, "--jobs", str(jobs))
                walls[k].append(wall)
                cpus[k].append(cpu)
                tables[k] = np.genfromtxt(out / f"{robot}_map.csv", delimiter=",", names=True)
        for k, python in enumerate(pythons):
            diff = max(float(np.abs(tables[k][c] - tables[0][c]).max()) for c in tables[0].dtype.names)
            print(f"| {python} | {_spread(walls[k])} | {_spread(cpus[k])} | {min(cpus[k]) / grid ** 2 * 1e3:.0f} ms | "
                  f"{diff:.1e} |")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def map_scaling(robot: str = "myriapod", grid: int = 11, local=(1, 2), dask=(1, 2, 3, 4), rounds: int = 2,
                only_dask: bool = False) -> None:
    """How `gaitrun map` scales with its workers: local processes (--jobs K) and a Dask LocalCluster of
    K single-threaded worker processes (--scheduler), wall and CPU min / median over ``rounds``."""
    print(f"\n### `gaitrun map {robot} --grid {grid}` on 1..N workers ({os.cpu_count()} cores), {rounds} rounds\n")
    print(f"load average before: {os.getloadavg()[0]:.2f}\n")
    print("| workers | wall min / median | speed-up (min wall) | CPU of the command and its workers min / median |")
    print("|---|---|---|---|")
    base = None
    with tempfile.TemporaryDirectory() as tmp:
        cases = ([(f"{k} local (--jobs {k})", k, None, False) for k in local]
                 + [("1 Dask, its default worker environment", 1, "dask", False)]
                 + [(f"{k} Dask, MALLOC_TRIM_THRESHOLD_ unset", k, "dask", True) for k in dask])
        for label, k, kind, tuned in cases:
            if only_dask and kind is None:
                continue
            walls, cpus = [], []
            for _ in range(rounds):
                if kind is None:
                    wall, cpu = _map_process(sys.executable, robot, grid, Path(tmp), "--jobs", str(k))
                else:
                    import dask
                    from distributed import Client, LocalCluster  # the cluster extra

                    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers: glibc then returns
                    # every freed work array to the OS and faults it in again (2x the CPU, 20x the page
                    # faults of a map here); unset, as a lab's dask config should for these sweeps.
                    trim = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None if tuned else 65536}
                    with dask.config.set(trim), LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                                                             dashboard_address=":0") as c:
                        with Client(c.scheduler_address) as client:
                            before = sum(t.user + t.system for t in client.run(os.times).values())
                            wall, cpu = _map_process(sys.executable, robot, grid, Path(tmp), "--scheduler",
                                                     c.scheduler_address)
                            cpu += sum(t.user + t.system for t in client.run(os.times).values()) - before
                walls.append(wall)
                cpus.append(cpu)
            base = base or min(walls)
            print(f"| {label} | {_spread(walls)} | {base / min(walls):.2f}x | {_spread(cpus)} |")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def fit_model_scaling(jobs=(1, 2), rounds: int = 2, bootstrap: int = 200) -> None:
    """`gaitrun campaign fit-model DIR` with --jobs 1 and --jobs 2 alternating, on synthetic analysed
    campaigns of the myriapod (the tests' own: tests/test_model_fit.py, each cycle the model's BL and
    yaw at a known friction ratio plus noise): the test's 5 gaits and a sweep of 18; wall and CPU of
    the command and its workers, min / median over ``rounds``. The model's cells (distinct gaits x
    the grid of the free parameter) run on the workers; the bootstrap's refits stay in the command,
    so its share (timed in this process with one job) bounds the speed-up."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_model_fit import GAITS, _robot_file, _synthetic_campaign

    from gaitrun.tracking import model_fit

    sweep = [(0.5, round(0.1 * k, 1), body) for k in range(1, 10) for body in ("rule", "none")]
    print(f"\n### `gaitrun campaign fit-model DIR --bootstrap {bootstrap}`, --jobs {' and '.join(map(str, jobs))} "
          f"alternating, {rounds} rounds ({os.cpu_count()} cores)\n")
    print(f"load average before: {os.getloadavg()[0]:.2f}\n")
    print("| campaign | cells | model table / whole fit in-process (1 job) | --jobs | wall min / median | "
          "speed-up (min wall) | CPU of the command and its workers min / median |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, gaits in (("5 gaits x 2 trials (the test's)", GAITS), ("18 gaits x 2 trials", sweep)):
            root = Path(tmp) / str(len(gaits))
            root.mkdir()
            folder = _synthetic_campaign(root, _robot_file(root, 1.0), gaits=gaits)
            robot, trials = load_robot(str(root / "myriapod.yaml")), model_fit.read_trials(folder / "analysis")
            free = model_fit.free_parameter(robot)
            t = time.perf_counter()
            model_fit.model_table(robot, trials, free, free.grid())
            table = time.perf_counter() - t
            t = time.perf_counter()
            model_fit.fit_ground(robot, trials, bootstrap=bootstrap)
            whole = time.perf_counter() - t
            walls: dict[int, list[float]] = {k: [] for k in jobs}
            cpus: dict[int, list[float]] = {k: [] for k in jobs}
            for _ in range(rounds):
                for k in jobs:
                    wall, cpu = _gaitrun_process(sys.executable, ["campaign", "fit-model", str(folder), "--json",
                                                                  "--bootstrap", str(bootstrap), "--jobs", str(k)],
                                                 root)
                    walls[k].append(wall)
                    cpus[k].append(cpu)
            cells = len(set(gaits)) * model_fit.GRID
            for k in jobs:
                print(f"| {name} | {cells} | {table:.1f} / {whole:.1f} s | {k} | {_spread(walls[k])} | "
                      f"{min(walls[jobs[0]]) / min(walls[k]):.2f}x | {_spread(cpus[k])} |")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def predict_timing() -> None:
    print("\n### `gaitrun predict` (fresh process, --body gm, D = 0.5, Phi_lat = 0.1)\n")
    print("| robot | wall time (process) | predict() in-process, cold gm |")
    print("|---|---|---|")
    for name in NAMES:
        robot = load_robot(name)
        body_optimum.cache_clear()
        t = time.perf_counter()
        P.predict(robot, 0.5, 0.1, body="gm")
        inproc = time.perf_counter() - t
        print(f"| {name} | {min(predict_cli_seconds(name) for _ in range(2)):.2f} s | {inproc:.2f} s |")


def stokes_check() -> None:
    B = {n: Body.from_robot(load_robot(n)) for n in NAMES}
    print("\n### Linearity gap and the torus Stokes check (D = 0.5, Phi_lat = 0.2, 48 x 48 grid)\n")
    print("| robot | gap median | gap overall | line-integral diff (k 0 vs 12) | band integral of H_x | "
          "exact SE(2) diff |")
    print("|---|---|---|---|---|---|")
    for n in ("quadruped", "hexapod", "myriapod"):
        D = 0.75 if n == "quadruped" else 0.5
        conn = local_connection(B[n], D, 0.2, 48)
        gap = linearity_gap(B[n], D, 0.2, conn)
        H = height_functions(conn)
        lines = diagonal_lines(conn.A.sum(-1)).sum(1) * (2 * np.pi / 48)
        exact = scan_phase_offsets(B[n], D, 0.2, 48).displacement
        print(f"| {n} (D={D}) | {gap['median']:.2f} | {gap['overall']:.2f} | {lines[0, 0] - lines[12, 0]:+.4f} m | "
              f"{band_integral(H, 0, 12)[0]:+.4f} m | {exact[0, 0] - exact[12, 0]:+.4f} m |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the scipy comparison and the map timing")
    ap.add_argument("--baseline", default=BASELINE, metavar="REV", help=f"git revision of the previous solver "
                    f"(default {BASELINE})")
    ap.add_argument("--map-python", action="append", default=[], metavar="PYTHON",
                    help="also time `gaitrun map` with this interpreter's installation (repeatable; the "
                         "current one always runs), e.g. a virtualenv of the previous version")
    ap.add_argument("--only", choices=("scipy", "map", "scaling", "batch", "fit-model"), help="run just that part")
    ap.add_argument("--rounds", type=int, default=1, metavar="N", help="rounds of the map timings (min / median)")
    ap.add_argument("--figures", type=Path, default=ROOT / "benchmarks" / "figures")
    args = ap.parse_args()
    args.figures.mkdir(parents=True, exist_ok=True)

    def part(name: str) -> bool:  # --only NAME runs that part alone; --quick skips the slow ones
        return args.only == name or (args.only is None and not args.quick)

    if part("scipy"):
        scipy_comparison(rev=args.baseline)
    if part("map"):
        map_timing([sys.executable] + args.map_python, rounds=args.rounds)
    if part("batch"):
        batch_scaling()
    if part("scaling"):
        map_scaling(rounds=args.rounds)
    if part("fit-model"):
        fit_model_scaling(rounds=max(args.rounds, 2))
    if args.only:
        return
    predict_timing()
    solve_costs()
    stokes_check()
    from gaitrun.gaits.mechanics.heightmap import heightmap

    draw_heightmap(heightmap(load_robot("hexapod"), 0.5, 0.3, n=64), args.figures / "hexapod_heightmap.png")
    print(f"figure: {args.figures / 'hexapod_heightmap.png'}")


if __name__ == "__main__":
    main()
