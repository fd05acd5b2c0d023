"""`gaitrun campaign run FILE` (every trial of a campaign, one run log each) and
`gaitrun campaign analyze DIR --takes TAKES_DIR` (runs matched to Motive takes -> results.csv,
a Fig. 6-style figure and a Markdown report)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gaitrun.commands.virtual_mocap import check_mocap, recorder_for
from gaitrun.errors import ArgumentError, GaitrunError
from gaitrun.messages import error
from gaitrun.options import add_sweep_arguments, sweep_jobs

if TYPE_CHECKING:  # rich and the heavy modules load when the command runs (issue 26)
    from rich.console import Console

    from gaitrun.tracking.campaign_plan import Plan, Trial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "The README shows a campaign file and the whole workflow.")
    sub = parser.add_subparsers(dest="campaign_command", metavar="ACTION", parser_class=type(parser), required=True)
    run = sub.add_parser("run", help="run every trial of a campaign file, pausing between trials",
                         description="run every trial of a campaign file, pausing between trials",
                         epilog="One run log per trial under one folder with campaign.csv; between trials Enter "
                                "runs the next, r redoes the last, q stops; the same command again resumes at the "
                                "first trial not completed.")
    run.add_argument("file", metavar="FILE.yaml", help="campaign file: robot, defaults, gaits and/or grid")
    run.add_argument("-o", "--output", "--dir", type=Path, default=None, metavar="DIR",
                     help="campaign folder (default campaigns/<file name>); an existing one is resumed")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--port", default=None, help="serial port of the adapter (default: the one found)")
    where.add_argument("--dry-run", action="store_true", help="every trial on a virtual bus (no hardware)")
    run.add_argument("--shuffle", action="store_true", help="run the trials in a random order (see --seed)")
    run.add_argument("--seed", type=int, default=None, help="seed of --shuffle (recorded; needed to resume)")
    run.add_argument("--yes", action="store_true", help="no pause between trials and no torque question")
    run.add_argument("--readback", type=float, default=0.0, metavar="HZ", help="present positions into present.csv")
    run.add_argument("--max-speed", type=float, default=60.0, metavar="DEG_S", help="peak joint speed of the ramps")
    run.add_argument("--quiet", action="store_true", help="no live display during trials")
    run.add_argument("--allow-fast", action="store_true",
                     help="run gaits faster than the servos turn or with < 20 setpoints per cycle")

    an = sub.add_parser("analyze", help="match trials to Motive takes; results.csv, Fig. 6-style figure, report",
                        description="match trials to Motive takes; results.csv, Fig. 6-style figure, report",
                        epilog="A trial that recorded Motive's stream (mocap.csv) is analysed from it; a take, where "
                               "one matches too, is cross-checked against it. Other trials are matched by take "
                               "name, else by wall clock, and each is analysed: "
                               "results.csv, fig6.png (BL/cycle against Phi_lat, measured and model) and report.md; "
                               "a progress bar per stage on a terminal.")
    an.add_argument("dir", metavar="DIR", help="campaign folder (with campaign.csv)")
    an.add_argument("--takes", default=None, metavar="TAKES_DIR",
                    help="folder of Motive CSV exports (not needed for trials that recorded --mocap / mocap:)")
    an.add_argument("--clock-offset", type=float, default=0.0, metavar="S",
                    help="Motive PC clock minus robot PC clock, s: take time = run time + offset (default 0)")
    an.add_argument("--tolerance", type=float, default=2.0, metavar="S",
                    help="how far a run's gait may stick out of its take and still match, s (default 2)")
    an.add_argument("--align", choices=("auto", "clock", "onset"), default="auto",
                    help="first cycle at the run's first gait tick by the clocks, or at the motion onset "
                         "detected in the take (auto: clock when both clocks are known, else onset)")
    an.add_argument("--rigid-body", default=None, metavar="NAME", help="the robot's rigid body (default: robot file)")
    an.add_argument("--body-length", type=float, default=None, metavar="M", help="body length (default: robot file)")
    an.add_argument("--forward-axis", default=None, metavar="AXIS", help="rigid body's forward axis (robot file)")
    an.add_argument("--up-axis", default=None, metavar="AXIS", help="rigid body's up axis (robot file)")
    an.add_argument("--world-up", default="+Y", metavar="AXIS", help="the takes' world up axis (+Y, or +Z)")
    an.add_argument("--heading-offset", type=float, default=0.0, metavar="DEG",
                    help="rigid body's forward axis turned this far counter-clockwise from the robot's")
    an.add_argument("--max-gap", type=float, default=None, metavar="S",
                    help="longest tracking gap to interpolate, s (default 0.1 of a cycle)")
    an.add_argument("--length-units", default=None, metavar="UNITS",
                    help="units of the takes' lengths (m, cm, mm), overriding their Length Units key (or its absence)")
    an.add_argument("-o", "--output", "--out", type=Path, default=None, metavar="DIR",
                    help="where results go (default DIR/analysis)")
    an.add_argument("--ground", type=Path, default=None, metavar="FILE",
                    help="ground overlay from `campaign fit-model` for the model's predictions and curves")
    an.add_argument("--json", action="store_true", help="print one JSON object (files written, notes, result rows)")

    fm = sub.add_parser("fit-model", help="fit the ground model's free parameters to the analysed trials",
                        description="fit the ground model's free parameters to the analysed trials",
                        epilog="After `campaign analyze`: least squares of the model's BL/cycle and yaw against "
                               "each trial's measured means (weighted by their standard errors), the uncertainty "
                               "by bootstrap over cycles, and the leave-one-trial-out BL/cycle error before and "
                               "after. The fitted ground is written as an overlay (the robot file is never "
                               "changed): give it to predict, map or campaign analyze with --ground FILE.")
    fm.add_argument("dir", metavar="DIR", help="campaign folder (with analysis/results.csv and analysis/cycles.csv)")
    fm.add_argument("--analysis", type=Path, default=None, metavar="DIR",
                    help="where campaign analyze wrote (default DIR/analysis)")
    fm.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                    help="the overlay (default: NAME.ground.yaml beside the robot file; in DIR for a shipped robot)")
    fm.add_argument("--bootstrap", type=int, default=200, metavar="N", help="bootstrap resamples (default 200)")
    fm.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0; recorded in the overlay)")
    add_sweep_arguments(fm)
    fm.add_argument("--json", action="store_true", help="print one JSON object instead of text")

    sg = sub.add_parser("suggest", help="the next gaits to try, from the fitted model, as a campaign file",
                        description="the next gaits to try, from the fitted model, as a campaign file",
                        epilog="After `campaign fit-model`: half the gaits the fitted model predicts fastest, the "
                               "rest those whose prediction is least certain (moves most across the fit's "
                               "bootstrap interval), none already tried; written as a campaign file for "
                               "`campaign run`.")
    sg.add_argument("dir", metavar="DIR", help="campaign folder (analysed and fitted)")
    sg.add_argument("-n", type=int, default=6, metavar="K", help="how many gaits (default 6)")
    sg.add_argument("--ground", type=Path, default=None, metavar="FILE",
                    help="the overlay fit-model wrote (default: where it writes)")
    sg.add_argument("--trials", type=int, default=3, metavar="N", help="trials per suggested gait (default 3)")
    sg.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                    help="campaign file to write (default DIR/suggested.yaml)")
    add_sweep_arguments(sg)


def run(args: argparse.Namespace, console: Console) -> int:
    if args.campaign_command == "run":
        return _run(args, console)
    if args.campaign_command == "fit-model":
        return _fit_model(args, console)
    if args.campaign_command == "suggest":
        return _suggest(args, console)
    from gaitrun.tracking.campaign_analysis import AnalysisOptions, analyze_campaign

    options = AnalysisOptions(clock_offset_s=args.clock_offset, tolerance_s=args.tolerance, align=args.align,
                              rigid_body=args.rigid_body, body_length_m=args.body_length, forward=args.forward_axis,
                              up=args.up_axis, world_up=args.world_up, heading_offset_deg=args.heading_offset,
                              max_gap_s=args.max_gap, length_units=args.length_units, ground=args.ground)
    out = args.output or Path(args.dir) / "analysis"
    from gaitrun.progress import progress_bars

    with progress_bars("", quiet=args.json) as bar:
        report = analyze_campaign(Path(args.dir), Path(args.takes) if args.takes else None, out, options,
                                  progress=bar)
    if args.json:
        print(json.dumps(report.as_json()))
        return 1 if report.problem else 0
    for line in report.lines:
        console.print(line, highlight=False, soft_wrap=True, markup=False)
    console.print(f"results: {report.results_csv}\nfigure: {report.figure or 'none (no trial analysed)'}\n"
                  f"report: {report.markdown}", markup=False, highlight=False, soft_wrap=True)
    if report.problem:
        error(report.problem)
        return 1
    return 0


# ---------------------------------------------------------------- campaign run


def _run(args: argparse.Namespace, console: Console) -> int:
    from rich.markup import escape

    from gaitrun import bench
    from gaitrun.robots import load_robot
    from gaitrun.runner.campaign_trials import run_trials
    from gaitrun.runner.experiment import RunOptions
    from gaitrun.tracking.campaign_plan import PLAN_COPY, CampaignError, load_plan, resume, write_index

    if args.readback < 0 or args.max_speed <= 0:
        raise ArgumentError("--readback must be 0 or more and --max-speed positive")
    plan = load_plan(args.file)
    check_mocap(plan.mocap, args.dry_run, where=f"{args.file}: mocap:")
    robot = load_robot(plan.robot)
    folder = args.output or Path("campaigns") / Path(args.file).stem
    trials = plan.trials(args.shuffle, args.seed)
    if args.shuffle and args.seed is None and (folder / "campaign.csv").exists():
        raise CampaignError(f"{folder} exists: resuming a shuffled campaign needs its --seed")
    trials = resume(plan, folder, trials)
    _print_plan(console, plan, trials)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / PLAN_COPY).write_bytes(plan.path.read_bytes())
    write_index(folder, trials)
    template = RunOptions(log_dir=folder, port=args.port, dry_run=args.dry_run, yes=args.yes, quiet=args.quiet,
                          readback_hz=args.readback, max_speed_dps=args.max_speed, allow_fast=args.allow_fast)
    pause = not args.yes and sys.stdin.isatty()

    with bench.open_port(args, robot) as (port, _vb):  # one virtual bus for the whole campaign with --dry-run
        return run_trials(plan, folder, trials, template, port, console,
                          ask=(lambda prompt: bench.ask(console, escape(prompt))) if pause else None,
                          confirm=lambda summary: bench.confirm_torque(console, summary),
                          mocap_for=None if plan.mocap is None else
                          lambda gait, cycles: recorder_for(plan.mocap, robot, gait, cycles, dry_run=args.dry_run))


def _print_plan(console: Console, plan: Plan, trials: list[Trial]) -> None:
    from rich.table import Table

    t = Table(title=f"campaign {plan.path.name}: {plan.robot}, {len(trials)} trials", box=None, padding=(0, 1))
    for col in ("trial", "gait", "repeat", "cycles", "status"):
        t.add_column(col)
    for tr in trials:
        t.add_row(str(tr.trial), tr.gait.describe(), f"{tr.repeat}/{tr.gait.trials}", str(tr.gait.cycles), tr.status)
    console.print(t)


# ---------------------------------------------------------------- campaign fit-model


def _fit_model(args: argparse.Namespace, console: Console) -> int:
    from gaitrun.gaits.mechanics.executors import sweep_executor
    from gaitrun.robots.ground_overlay import overlay_path, write_overlay
    from gaitrun.tracking.campaign_analysis import campaign_robot
    from gaitrun.tracking.model_fit import fit_ground, read_trials

    if args.bootstrap < 10:
        raise ArgumentError(f"--bootstrap must be at least 10, got {args.bootstrap}")
    jobs = sweep_jobs(args)
    folder = Path(args.dir)
    analysis = args.analysis or folder / "analysis"
    with sweep_executor(jobs, args.scheduler) as executor:  # first: a bad --scheduler before any file
        trials = read_trials(analysis)
        robot = campaign_robot(folder)
        result = fit_ground(robot, trials, bootstrap=args.bootstrap, seed=args.seed, executor=executor)
    path = args.output or overlay_path(robot, folder)
    fit = result.as_json() | {"campaign": str(folder), "bootstrap": args.bootstrap, "seed": args.seed}
    write_overlay(robot, result.params, fit, path)
    if args.json:
        print(json.dumps(fit | {"overlay": str(path)}))
        return 0
    console.print(f"{robot.name}: {result.parameter} = {result.value:.3f} ± {result.sd:.3f} (bootstrap sd over "
                  f"cycles; 16-84 % {result.interval[0]:.3f}..{result.interval[1]:.3f}); the robot file says "
                  f"{result.start:.3g}. {result.trials} trials, {result.cycles} cycles.", markup=False, highlight=False)
    console.print(f"leave-one-trial-out BL/cycle error (RMS): {result.loto_before:.4f} with the robot file's ground, "
                  f"{result.loto_after:.4f} fitted", markup=False, highlight=False)
    if result.at_edge:
        console.print("note: the fit is at the edge of the searched range; the data do not pin the parameter",
                      markup=False, highlight=False)
    console.print(f"wrote {path} (use: --ground {path})", markup=False, highlight=False)
    return 0



def _suggest(args: argparse.Namespace, console: Console) -> int:
    import yaml

    from gaitrun.gaits.mechanics.executors import sweep_executor
    from gaitrun.robots.ground_overlay import apply_overlay, overlay_path, shipped
    from gaitrun.tracking.campaign_analysis import campaign_robot
    from gaitrun.tracking.model_fit import read_trials, suggest_gaits

    if not 1 <= args.n <= 50 or args.trials < 1:
        raise ArgumentError(f"-n must be within 1..50 and --trials at least 1, got -n {args.n}, --trials {args.trials}")
    jobs = sweep_jobs(args)
    folder = Path(args.dir)
    with sweep_executor(jobs, args.scheduler) as executor:  # first: a bad --scheduler before any file
        robot = campaign_robot(folder)
        path = args.ground or overlay_path(robot, folder)
        fitted = apply_overlay(robot, path)
        fit = (yaml.safe_load(path.read_text()) or {}).get("fit") or {}
        interval = fit.get("interval_16_84")
        if not (isinstance(interval, list) and len(interval) == 2):
            raise GaitrunError(f"{path}: no fit interval (fit.interval_16_84); write the overlay with "
                               f"`campaign fit-model`")
        tried = {(round(t.D, 6), round(t.phi, 6), "none" if t.phase_offset is None else "rule")
                 for t in read_trials(folder / "analysis")}
        gaits = suggest_gaits(fitted, (float(interval[0]), float(interval[1])), tried, args.n, executor)
    plan = {"robot": robot.name if shipped(robot) else str(robot.path),
            "defaults": {"trials": args.trials},
            "gaits": [{"D": g.D, "phi": g.phi, "body": g.body} for g in gaits]}
    out = args.output or folder / "suggested.yaml"
    lines = [f"# gaitrun campaign suggest: next gaits for {robot.name} with the ground of {path.name}",
             *[f"#   D {g.D:g}, phi {g.phi:g}, {g.body}: {g.bl:.3f} BL/cycle predicted (+- {g.spread / 2:.3f}); "
               f"{g.why}" for g in gaits]]
    out.write_text("\n".join(lines) + "\n" + yaml.safe_dump(plan, sort_keys=False))
    for line in lines[1:]:
        console.print(line[4:], markup=False, highlight=False)
    console.print(f"wrote {out} (run it: gaitrun campaign run {out})", markup=False, highlight=False)
    return 0
