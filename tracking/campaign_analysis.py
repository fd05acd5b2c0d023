"""A campaign's runs against its Motive takes: per-trial and per-gait BL/cycle, drift, yaw,
roll/pitch, with the model's prediction; ``results.csv``, a Fig. 6 (right column)-style figure
and a Markdown report.

Per trial: the cycles of its run (``cycles`` of meta.json) from the run's first gait tick in the
take (see :mod:`tracking.matching`), analysed by :func:`tracking.cycles.analyze`; cycles outside
the take are left out and said, with how far off the clocks look. With ``align="auto"`` a trial
whose gait the clocks put outside its take (a take named in campaign.csv, a Motive clock an hour
off) is aligned by the motion onset instead, with a note. Per gait: BL/cycle mean and SD over all
the cycles of its trials (``bl_sd``) and the SD of its trial means (``bl_sd_trials``); drift, yaw,
roll and pitch averaged over its trials. A campaign in which no trial could be analysed has a
:attr:`CampaignReport.problem` (the command exits 1) and no figure.

A trial whose run recorded Motive's stream (``mocap.csv``, ``--mocap`` or a campaign file's
``mocap:``) is analysed from it (:func:`tracking.mocap_run.analyze_run_dir`: no take, no matching);
a take only serves the trials without one. When such a trial also has a take, both are analysed and
compared: they agree when their BL/cycle differ by at most :data:`CROSS_CHECK_BL` or
:data:`CROSS_CHECK_REL` of the streamed value, whichever is larger; a disagreement is a warning in
the trial's notes and the report, and the streamed value stays the trial's.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path
from typing import Callable

import numpy as np

from gaitrun.errors import GaitrunError
from gaitrun.gaits.mechanics.predict import predict
from gaitrun.robots import load_robot
from gaitrun.robots.ground_overlay import apply_overlay
from gaitrun.tracking.campaign_plan import DONE, read_index
from gaitrun.tracking.cycles import IMPLAUSIBLE, analyze
from gaitrun.tracking.matching import UNMATCHED, Match, RunInfo, clock_hint, match_runs, motion_onset, take_span_s
from gaitrun.tracking.mocap_run import analyze_run_dir, has_mocap
from gaitrun.tracking.motive import read_take
from gaitrun.tracking.orientation import floor_position
from gaitrun.tracking.runmeta import RunLogError, gait_value, read_meta
from gaitrun.tracking.take_errors import TakeError

RESULT_COLUMNS = [
    "kind", "trial", "gait", "D", "phi", "body", "phase_offset", "freq_hz", "run", "take", "matched_by", "aligned_by",
    "start_s", "n_trials", "n_cycles", "bl_mean", "bl_sd", "bl_sd_trials", "lateral_bl_mean", "lateral_bl_sd",
    "yaw_deg_per_cycle_mean", "yaw_deg_per_cycle_sd", "roll_deg_mean", "roll_deg_sd", "pitch_deg_mean",
    "pitch_deg_sd", "predicted_bl", "predicted_stability", "notes",
]
CURVE_PHIS = np.round(np.linspace(0.025, 0.975, 39), 4)  # the model's curves, with each measured phi added
CYCLES_CSV = "cycles.csv"  # every analysed cycle (trial, cycle, bl, yaw_deg): campaign fit-model's bootstrap
CROSS_CHECK_BL = 0.005  # streamed and take BL/cycle agree within this (BL/cycle) ...
CROSS_CHECK_REL = 0.02  # ... or this fraction of the streamed value, whichever is larger
STREAMED = "streamed (mocap.csv)"  # matched_by of a trial analysed from its own motion capture


@dataclass(frozen=True)
class AnalysisOptions:
    clock_offset_s: float = 0.0
    tolerance_s: float = 2.0
    align: str = "auto"  # 'auto', 'clock' or 'onset'
    rigid_body: str | None = None
    body_length_m: float | None = None
    forward: str | None = None
    up: str | None = None
    world_up: str = "+Y"
    heading_offset_deg: float = 0.0
    max_gap_s: float | None = None
    length_units: str | None = None  # overrides every take's Length Units key (or its absence)
    ground: Path | None = None  # a ground overlay (campaign fit-model) for the model's predictions


@dataclass
class CampaignReport:
    results_csv: Path
    figure: Path | None  # None when no trial was analysed (a figure of model curves alone says nothing)
    markdown: Path
    rows: list[dict] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)  # what the command prints
    problem: str | None = None  # why no trial was analysed, and what to try
    curves: dict = field(default_factory=dict)  # (D, body) -> (phi, model BL/cycle): the figure's model curves

    @property
    def analysed(self) -> int:
        """Trials with at least one analysed cycle."""
        return sum(1 for r in self.rows if r.get("kind") == "trial" and r.get("n_cycles"))

    def as_json(self) -> dict:
        """Files written, the printed lines, the problem and the result rows, as plain JSON data."""
        return {"results": str(self.results_csv), "figure": None if self.figure is None else str(self.figure),
                "report": str(self.markdown), "lines": list(self.lines), "problem": self.problem,
                "rows": [{k: _json_value(v) for k, v in r.items()} for r in self.rows]}


def _json_value(value):
    """A result cell as JSON: numpy scalars as numbers, NaN as null, lists kept, anything else as text."""
    if hasattr(value, "item"):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return None if math.isnan(value) else value
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    return str(value)


def _runs(folder: Path, rows: list[dict]) -> tuple[list[RunInfo], dict[int, dict], list[str]]:
    runs, metas, notes = [], {}, []
    for r in rows:
        trial = int(r["trial"])
        if r.get("status") != DONE or not r.get("run"):
            notes.append(f"trial {trial} ({r['gait']}): status {r.get('status') or 'none'!r}, not analysed")
            continue
        run_dir = folder / r["run"]
        try:
            meta = read_meta(run_dir)
            freq, cycles = gait_value(meta, "freq_hz", run_dir), int(meta["cycles"])
        except (RunLogError, KeyError, TypeError, ValueError) as err:
            notes.append(f"trial {trial}: {run_dir}/meta.json unreadable ({type(err).__name__}: {err}), not analysed")
            continue
        t0 = datetime.fromisoformat(meta["t0_utc"]) if meta.get("t0_utc") else None
        start = datetime.fromisoformat(meta["start_time"]) if meta.get("start_time") else None
        local = start.utcoffset() if start is not None and start.utcoffset() is not None else timedelta(0)
        runs.append(RunInfo(trial, r["gait"], run_dir, t0, local, cycles / freq, (r.get("take") or "").strip()))
        metas[trial] = meta
    return runs, metas, notes


def _robot_of(meta: dict):
    """The robot a run used: its robot file if it is still there, else the shipped robot of its name."""
    robot_file = Path(meta.get("robot_file") or "")
    return load_robot(str(robot_file) if robot_file.is_file() else meta["robot"])


def campaign_robot(folder: Path):
    """The robot of a campaign folder: its first completed run's."""
    runs, metas, _ = _runs(folder, read_index(folder))
    if not runs:
        raise TakeError(f"{folder}: no completed trial with a readable meta.json; run the campaign first")
    return _robot_of(metas[runs[0].trial])


Progress = Callable[[str, int, int], None]  # (stage, done, total), for a progress bar


def _no_progress(stage: str, done: int, total: int) -> None:
    return None


def _read_takes(takes_dir: Path, progress: Progress = _no_progress,
                length_units: str | None = None) -> tuple[list, list[str]]:
    if not takes_dir.is_dir():
        raise TakeError(f"{takes_dir}: expected a folder of Motive CSV exports (--takes), got "
                        f"{'a file' if takes_dir.exists() else 'nothing'}")
    takes, notes = [], []
    paths = sorted(takes_dir.glob("*.csv"))
    for k, path in enumerate(paths, 1):
        try:
            takes.append(read_take(path, length_units=length_units))
        except TakeError as err:
            notes.append(f"take {path.name} not used: {err}")
        progress("reading takes", k, len(paths))
    if not takes:
        raise TakeError(f"{takes_dir}: expected Motive CSV exports (*.csv), got none readable")
    return takes, notes


class _Predictions:
    """The model's BL/cycle and stability per gait, computed once per (D, phi, coordination)."""

    def __init__(self, robot):
        self.robot, self.cache = robot, {}

    def __call__(self, D: float, phi: float, body: str, phase_offset: float | None):
        key = (round(D, 9), round(phi, 9), body, None if phase_offset is None else round(phase_offset, 9))
        if key not in self.cache:
            try:
                if not body:  # phi_0 given, no --body choice
                    p = predict(self.robot, D, phi, phase_offset=phase_offset, notes=False)
                else:
                    p = predict(self.robot, D, phi, body=body, notes=False)
                self.cache[key] = (p.bl_per_cycle, p.stability)
            except GaitrunError:
                self.cache[key] = (None, None)
        return self.cache[key]


def _body_choice(gait: dict) -> str:
    """meta.json's ``gait.body`` as a ``--body`` choice; "" when phi_0 was given (older logs say "offset")."""
    body = gait.get("body")
    return "" if body in (None, "offset") else str(body)


def _base_row(m: Match, meta: dict, model) -> dict:
    """A trial's row before its analysis: the gait, the run, the take, the model's prediction."""
    g = meta["gait"]
    row = {"kind": "trial", "trial": m.run.trial, "gait": m.run.gait, "D": g.get("D"), "phi": g.get("phi"),
           "body": _body_choice(g), "phase_offset": g.get("phase_offset"), "run": m.run.run_dir.name,
           "take": m.take.path.name if m.take is not None else "", "matched_by": m.method, "n_trials": 1}
    row["predicted_bl"], row["predicted_stability"] = model(float(g["D"]), float(g["phi"]), row["body"],
                                                             g.get("phase_offset"))
    row["freq_hz"] = g.get("freq_hz")
    return row


def _analysed(row: dict, a, notes: list[str]) -> dict:
    """``row`` with analysis ``a``'s numbers and notes (a take's or the streamed motion's)."""
    s = a.summary()
    row.update(n_cycles=len(a.cycles), bl_mean=s["bl_per_cycle"]["mean"], bl_sd=s["bl_per_cycle"]["sd"],
               lateral_bl_mean=s["lateral_bl_per_cycle"]["mean"], lateral_bl_sd=s["lateral_bl_per_cycle"]["sd"],
               yaw_deg_per_cycle_mean=s["yaw_deg_per_cycle"], yaw_deg_per_cycle_sd=s["yaw_deg_per_cycle_sd"],
               roll_deg_mean=s["roll_deg"]["mean"], roll_deg_sd=s["roll_deg"]["sd"],
               pitch_deg_mean=s["pitch_deg"]["mean"], pitch_deg_sd=s["pitch_deg"]["sd"])
    row["_bl"] = [c.bl for c in a.cycles]
    row["_implausible"] = any(n.startswith(IMPLAUSIBLE) for n in a.notes)
    row["_cycles"] = [(c.index, c.bl, c.yaw_deg) for c in a.cycles]
    row["_notes"] = notes + list(a.notes)
    row["notes"] = "; ".join(row["_notes"])
    return row


def _streamed_row(m: Match, meta: dict, robot, options: AnalysisOptions, model) -> dict:
    """A trial analysed from its run's own motion capture; with a take too, the two compared."""
    row = _base_row(m, meta, model)
    row.update(matched_by=STREAMED if m.take is None else f"{STREAMED}; take by {m.method}",
               aligned_by="the run's clock (NatNet timestamps)", start_s=0.0)
    try:
        a, _, _ = analyze_run_dir(robot, m.run.run_dir, rigid_body=options.rigid_body,
                                  body_length_m=options.body_length_m, forward=options.forward, up=options.up,
                                  max_gap_s=options.max_gap_s, heading_offset_deg=options.heading_offset_deg)
    except TakeError as err:
        row["_notes"] = [f"streamed motion not analysed: {err}"]
        row["notes"] = row["_notes"][0]
        return row
    _analysed(row, a, [])
    if m.take is not None:
        row["_notes"].append(_cross_check(row, _trial_row(m, meta, robot, options, model), m.take.path.name))
        row["notes"] = "; ".join(row["_notes"])
    return row


def _cross_check(streamed: dict, take: dict, name: str) -> str:
    """The note comparing a trial's streamed BL/cycle with its take's (see the module docstring)."""
    if take.get("bl_mean") is None or streamed.get("bl_mean") is None:
        why = take.get("notes") or "no cycle analysed"
        return f"cross-check: take {name} gives no BL/cycle to compare ({why})"
    s, t = streamed["bl_mean"], take["bl_mean"]
    tol = max(CROSS_CHECK_BL, CROSS_CHECK_REL * abs(s))
    streamed["_crosscheck"] = abs(t - s) <= tol
    said = f"take {name} gives {t:.4f} BL/cycle over {take['n_cycles']} cycles, the streamed motion {s:.4f}"
    if abs(t - s) <= tol:
        return f"cross-check: {said}: they agree (within {tol:.4f})"
    return (f"warning: cross-check: {said}: they disagree by {t - s:+.4f} BL/cycle (more than {tol:.4f}); the "
            f"streamed value is used: is the take this trial's (name, --clock-offset, --align) and its rigid body?")


def _trial_row(m: Match, meta: dict, robot, options: AnalysisOptions, model) -> dict:
    row, g = _base_row(m, meta, model), meta["gait"]
    if m.take is None:
        row["_notes"] = [f"unmatched: {m.note}"]
        row["notes"] = row["_notes"][0]
        return row
    notes = []
    freq = float(g["freq_hz"])
    body_length = options.body_length_m or robot.geometry.body_length_m
    rigid = options.rigid_body or robot.tracking.rigid_body
    if rigid and not any(b.name == rigid for b in m.take.rigid_bodies) and len(m.take.rigid_bodies) == 1:
        notes.append(f"rigid body {m.take.rigid_bodies[0].name!r} used (the robot file names {rigid!r})")
        rigid = m.take.rigid_bodies[0].name
    common = dict(freq_hz=freq, body_length_m=body_length, rigid_body=rigid,
                  forward=options.forward or robot.tracking.forward_axis, up=options.up or robot.tracking.up_axis,
                  max_gap_s=options.max_gap_s, world_up=options.world_up, heading_offset_deg=options.heading_offset_deg,
                  max_cycles=int(meta["cycles"]))
    by_clock = m.run_start_in_take(options.clock_offset_s)
    if options.align == "clock" and by_clock is None:
        raise TakeError(f"trial {m.run.trial}: --align clock needs the run's t0_utc and the take's Capture Start "
                        f"Time; use --align onset")
    span, duration = take_span_s(m.take), m.run.duration_s
    inside = by_clock is not None and by_clock >= -options.tolerance_s and \
        by_clock + duration <= span + options.tolerance_s
    hint = lambda: clock_hint(m.take, rigid, options.world_up, body_length, by_clock,  # noqa: E731
                              options.clock_offset_s, "or --align onset")
    if options.align == "clock" or (options.align == "auto" and inside):
        start, how = by_clock, "clock (run t0_utc + offset - Capture Start Time)"
        if by_clock < float(m.take.time[0]) or by_clock + duration > span:  # cycles outside the take
            notes.append(hint())
    else:
        if options.align == "auto" and by_clock is not None:  # the clocks put the gait outside its take
            notes.append(f"by the clocks the run's gait lies at {by_clock:.1f} to {by_clock + duration:.1f} s of the "
                         f"take, which spans 0 to {span:.1f} s: aligned by motion onset instead (--clock-offset S if "
                         f"the Motive PC's clock is S s ahead)")
        body = m.take.asset(rigid, "Rigid Body") if rigid else m.take.rigid_bodies[0]
        onset = motion_onset(m.take.time, floor_position(body.position, options.world_up), body_length)
        if onset is None:
            row["_notes"] = notes + ["no motion onset found (the body never moves 0.1 BL)"]
            row["notes"] = "; ".join(row["_notes"])
            return row
        start, how = onset, "motion onset detected in the take"
    row["aligned_by"], row["start_s"] = how, round(start, 4)
    try:
        a = analyze(m.take, start_s=start, **common)
    except TakeError as err:  # one trial's take that cannot be analysed: said in its row, the rest go on
        row["_notes"] = notes + [f"not analysed: {err}"]
        row["notes"] = "; ".join(row["_notes"])
        return row
    return _analysed(row, a, notes)


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _gait_rows(trials: list[dict]) -> list[dict]:
    out = []
    for label in dict.fromkeys(r["gait"] for r in trials):
        rows = [r for r in trials if r["gait"] == label]
        analysed = [r for r in rows if r.get("_bl")]
        bl = [b for r in analysed for b in r["_bl"]]
        means = [r["bl_mean"] for r in analysed]
        first = rows[0]
        row = {k: first[k] for k in ("gait", "D", "phi", "body", "phase_offset", "predicted_bl", "predicted_stability")}
        notes = [] if len(analysed) == len(rows) else [f"{len(rows) - len(analysed)} of {len(rows)} trials not analysed"]
        flagged = [str(r["trial"]) for r in analysed if r.get("_implausible")]
        if flagged:
            notes.append(f"BL/cycle implausible in trial {', '.join(flagged)} (see the trial's notes)")
        row.update(kind="gait", n_trials=len(analysed), n_cycles=len(bl),
                   bl_mean=float(np.mean(bl)) if bl else None, bl_sd=float(np.std(bl, ddof=1)) if len(bl) > 1 else None,
                   bl_sd_trials=float(np.std(means, ddof=1)) if len(means) > 1 else None, notes="; ".join(notes),
                   freq_hz=first.get("freq_hz"), _cycles_per_trial=sorted({len(r["_bl"]) for r in analysed}))
        for k in ("lateral_bl_mean", "lateral_bl_sd", "yaw_deg_per_cycle_mean", "yaw_deg_per_cycle_sd", "roll_deg_mean",
                  "roll_deg_sd", "pitch_deg_mean", "pitch_deg_sd"):
            row[k] = _mean(r.get(k) for r in analysed)
        out.append(row)
    return out


def _curves(robot, gait_rows: list[dict], model,
            progress: Progress = _no_progress) -> dict[tuple[float, str], tuple[np.ndarray, np.ndarray]]:
    """Model BL/cycle against phi for every (D, body mode) of the campaign (not explicit offsets)."""
    keys = dict.fromkeys((float(r["D"]), str(r["body"])) for r in gait_rows if r["body"])
    grids = {(D, body): np.unique(np.concatenate([CURVE_PHIS, [float(r["phi"]) for r in gait_rows
                                                               if float(r["D"]) == D and r["body"] == body]]))
             for D, body in keys}
    total, done, curves = sum(len(p) for p in grids.values()), 0, {}
    for (D, body), phis in grids.items():
        bl = []
        for p in phis:
            bl.append(model(D, float(p), body, None)[0])
            done += 1
            progress("model curves", done, total)
        curves[(D, body)] = (phis, np.array(bl, dtype=float))
    return curves


def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return ""
    return f"{x:.6g}" if isinstance(x, float) else str(x)


def analyze_campaign(folder: Path, takes_dir: Path | None, out: Path, options: AnalysisOptions,
                     progress: Progress = _no_progress) -> CampaignReport:
    """Match, analyse and write results.csv, fig6.png and report.md into ``out``; ``progress``
    is told each stage's (done, total): reading takes, trials, model curves. When no trial could be
    analysed the report's ``problem`` says why and what to try, and no figure is drawn. ``takes_dir``
    None: the trials' own motion capture only (the module docstring)."""
    rows = read_index(folder)
    runs, metas, notes = _runs(folder, rows)
    if not runs:
        raise TakeError(f"{folder}: no completed trial to analyse ({len(rows)} in campaign.csv)")
    robot = apply_overlay(_robot_of(metas[runs[0].trial]), options.ground)
    streamed = {r.trial for r in runs if has_mocap(r.run_dir)}
    if takes_dir is None and len(streamed) < len(runs):
        raise TakeError(f"{folder}: {len(runs) - len(streamed)} of {len(runs)} trials recorded no motion capture "
                        f"(mocap.csv): give their Motive takes with --takes TAKES_DIR")
    takes, take_notes = ([], []) if takes_dir is None else _read_takes(takes_dir, progress, options.length_units)
    notes += take_notes
    if takes:
        matches, unmatched = match_runs(runs, takes, options.clock_offset_s, options.tolerance_s)
    else:
        matches, unmatched = [Match(r, None, UNMATCHED, note="no --takes") for r in runs], []
    model = _Predictions(robot)
    trial_rows = []
    for k, m in enumerate(matches, 1):
        row = (_streamed_row if m.run.trial in streamed else _trial_row)(m, metas[m.run.trial], robot, options, model)
        trial_rows.append(row)
        progress("trials", k, len(matches))
    gait_rows = _gait_rows(trial_rows)
    notes += [f"take {t.path.name} matched no run" for t in unmatched]
    if streamed:
        notes.append(f"{len(streamed)} of {len(runs)} trials analysed from their own motion capture (mocap.csv)")
    checked = [r for r in trial_rows if "_crosscheck" in r]
    if checked:
        bad = [str(r["trial"]) for r in checked if not r["_crosscheck"]]
        notes.append(f"cross-check of {len(checked)} trials with both mocap.csv and a take: "
                     f"{len(checked) - len(bad)} agree within {CROSS_CHECK_BL:g} BL/cycle or "
                     f"{CROSS_CHECK_REL:.0%}" + (f"; warning: trial {', '.join(bad)} disagree (see their notes)"
                                                 if bad else ""))
    methods = sorted({r["aligned_by"] for r in trial_rows if r.get("aligned_by")})
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.csv"
    with open(results, "w", newline="") as f:
        w = csv.DictWriter(f, RESULT_COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in trial_rows + gait_rows:
            w.writerow({k: _fmt(r.get(k)) for k in RESULT_COLUMNS})
    with open(out / CYCLES_CSV, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trial", "cycle", "bl", "yaw_deg"])
        w.writerows([r["trial"], i, _fmt(bl), _fmt(yaw)] for r in trial_rows for i, bl, yaw in r.get("_cycles", []))
    matched = sum(m.take is not None for m in matches)
    head = "no takes (--takes)" if takes_dir is None else f"{matched} of {len(runs)} runs matched to {len(takes)} takes"
    lines = [f"{head} (aligned by {'; '.join(methods) or 'nothing'})", *[f"note: {n}" for n in notes]]
    matched += len(streamed - {m.run.trial for m in matches if m.take is not None})  # a trial with motion
    lines += _trial_lines(trial_rows)
    analysed = sum(1 for r in trial_rows if r.get("n_cycles"))
    problem, figure, curves = None, None, {}
    if not analysed:
        problem = _nothing_analysed(matched, len(runs), len(takes), trial_rows, results)
    else:
        from gaitrun.tracking.plots import campaign_title, plot_campaign

        curves = _curves(robot, gait_rows, model, progress)
        figure = plot_campaign(gait_rows, curves, out / "fig6.png",
                               title=campaign_title(robot.name, folder.name, gait_rows))
    markdown = _report(out / "report.md", robot.name, folder, gait_rows, figure, lines, problem)
    return CampaignReport(results, figure, markdown, trial_rows + gait_rows, lines, problem, curves)


def _trial_lines(trial_rows: list[dict]) -> list[str]:
    """``trial 3: NOTE`` for every note of a trial; a note several trials share is one line (``trials
    1, 2, 3: NOTE``), so a warning every trial gives is said once."""
    by_note: dict[str, list[str]] = {}
    for r in trial_rows:
        for n in r.get("_notes", []):
            by_note.setdefault(n, []).append(str(r["trial"]))
    return [f"trial{'s' if len(trials) > 1 else ''} {', '.join(trials)}: {n}" for n, trials in by_note.items()]


def _nothing_analysed(matched: int, runs: int, takes: int, trial_rows: list[dict], results: Path) -> str:
    """Why no trial was analysed (the first trial's reason) and what to try."""
    reason = next((f"trial {r['trial']}: {r['notes']}" for r in trial_rows if r.get("notes")), "")
    what = "no run matched a take" if not matched else f"{matched} of {runs} runs matched but none could be analysed"
    return (f"no trial analysed: {what} ({takes} takes; {reason}); {results.name} lists every trial. Try "
            f"--clock-offset S (Motive PC clock minus robot PC clock), --tolerance S, or name each trial's take "
            f"in campaign.csv's take column and --align onset")


def _report(path: Path, robot: str, folder: Path, gait_rows: list[dict], figure: Path | None, lines: list[str],
            problem: str | None = None) -> Path:
    def num(x, digits: int = 3) -> str:
        return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}f}"

    def pm(m, s):
        return "n/a" if m is None else num(m) + ("" if s is None else f" ± {num(s)}")

    table = ["| gait | trials | cycles | BL/cycle (mean ± SD over cycles) | model BL/cycle | static stability | "
             "lateral BL/cycle | yaw deg/cycle |", "|---|---|---|---|---|---|---|---|"]
    for r in gait_rows:
        stab = r["predicted_stability"]
        table.append(f"| {r['gait']} | {r['n_trials']} | {r['n_cycles']} | {pm(r['bl_mean'], r['bl_sd'])} | "
                     f"{num(r['predicted_bl'])} | {'n/a' if stab is None else f'{100 * stab:.0f} %'} | "
                     f"{num(r['lateral_bl_mean'])} | {num(r['yaw_deg_per_cycle_mean'])} |")
    head = [f"# Campaign {folder.name}: {robot}", ""]
    head += [f"**No trial analysed.** {problem}", ""] if problem else []
    head += [f"![BL/cycle against Phi_lat, measured and predicted]({figure.name})", ""] if figure else []
    text = "\n".join([*head, *table, "",
                      "Per gait: BL/cycle mean and SD over every analysed cycle of its trials (three decimals "
                      "throughout); model: `gaitrun predict` for the same gait. Static stability is the model's "
                      "fraction of the cycle in which the centre of mass lies inside the stance feet's polygon; "
                      "0 % means it is never inside, or that at some instant all legs of one side (a sidewinder: "
                      "all modules) are in swing, as `gaitrun predict` says. Per-trial rows are in results.csv.",
                      "", "## Notes", "", *[f"- {line}" for line in lines], ""])
    path.write_text(text)
    return path
