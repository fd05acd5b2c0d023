"""A campaign's trial loop: each trial not yet done run through the runner in order, its ending
reported as a run's is, ``campaign.csv`` updated after each; the pause between trials."""

from __future__ import annotations

import contextlib
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, ContextManager

from rich.console import Console
from rich.markup import escape

from gaitrun.gaits import make_gait
from gaitrun.gaits.mechanics.gm_coordination import resolve_coordination
from gaitrun.messages import say
from gaitrun.robots import load_robot
from gaitrun.runner.experiment import Experiment, RunOptions
from gaitrun.runner.report import cautions, motion, run_held
from gaitrun.tracking.campaign_plan import DONE, Plan, Trial, write_index
from gaitrun.tracking.runmeta import RunLogError, read_meta

if TYPE_CHECKING:
    from gaitrun.runner.mocap_recorder import MocapRecorder


def run_trials(plan: Plan, folder: Path, trials: list[Trial], template: RunOptions, port: str, console: Console,
               ask: Callable[[str], str] | None = None, confirm: Callable[[str], bool] | None = None,
               mocap_for: Callable[[object, int], ContextManager[MocapRecorder | None]] | None = None) -> int:
    """Run the trials not yet completed, in order, updating ``campaign.csv`` after each; ``ask``
    (None: no pause) is offered the pause between trials: Enter next, ``r`` redo the last, ``q`` stop;
    ``mocap_for(gait, cycles)``: each trial's motion capture (its BL/cycle is said after it)."""
    robot = load_robot(plan.robot)
    names, err = {j.id: j.name for j in robot.joints}, Console(stderr=True)
    todo = [k for k, t in enumerate(trials) if t.status != DONE]
    said: set[str] = set()  # a warning every trial gives (an unstable gait, servos the file does not use) is said once
    i = 0
    while i < len(todo):
        k = todo[i]
        t = trials[k]
        g = t.gait
        coordination = resolve_coordination(robot, g.D, g.phi, g.body, g.phase_offset)
        gait = make_gait(robot, D=g.D, phi=g.phi, coordination=coordination, freq_hz=g.freq_hz)
        console.print(f"[bold]trial {t.trial}/{len(trials)}[/]: {escape(g.describe())} (repeat {t.repeat}/{g.trials}), "
                      f"{g.cycles} cycles at {gait.freq_hz:g} Hz", highlight=False)
        options = replace(template, cycles=g.cycles, rate_hz=g.rate_hz)
        # stop signals held off from the run until the index says what it did (gaitrun.runner.report)
        with mocap_for(gait, g.cycles) if mocap_for is not None else contextlib.nullcontext() as mocap:
            result, held = run_held(Experiment(robot, gait, options, console, confirm=confirm, said=said,
                                               mocap=mocap), port)
        try:
            cautions(result, names, err)
            line, _ = motion(robot, result.log_path)
            if line:
                say(console, f"trial {t.trial}: {line}")
            if result.log_path is not None:  # None: the port never opened, nothing ran
                if t.run:
                    t.discarded.append(t.run)  # an earlier attempt (interrupted, failed or redone) stays on disk
                t.run = result.log_path.relative_to(folder).as_posix()
                t.t0_utc = _t0(result.log_path)
            t.status = DONE if result.exit_code == 0 else result.stop_reason
            write_index(folder, trials)
        finally:
            held.release()
        if result.exit_code != 0:
            console.print(f"[bold red]trial {t.trial} {escape(result.stop_reason)}[/]: campaign stopped; run the same "
                          f"command again to resume from trial {t.trial}", highlight=False)
            return result.exit_code
        i += 1
        if ask is not None:
            nxt = f"trial {trials[todo[i]].trial}: {trials[todo[i]].gait.describe()}" if i < len(todo) else "the end"
            answer = ask(f"trial {t.trial} done. [Enter] next ({nxt}), [r] redo trial {t.trial}, [q] stop: ")
            answer = answer.strip().lower()
            if answer == "q":
                console.print(f"stopped after trial {t.trial}; run the same command again to resume")
                return 0
            if answer == "r":
                t.status = "redo"
                write_index(folder, trials)
                i -= 1
    done = sum(t.status == DONE for t in trials)
    console.print(f"[green]campaign: {done}/{len(trials)} trials completed[/]; index {escape(str(folder / 'campaign.csv'))}",
                  highlight=False, soft_wrap=True)
    return 0


def _t0(run_dir: Path) -> str:
    try:
        return str(read_meta(run_dir).get("t0_utc") or "")
    except RunLogError:
        return ""
