"""The end of a streaming command (`gaitrun ROBOT`, `gaitrun replay`): stop signals held off
around the run, and the run's last lines and exit code.

`Experiment.run` installs its own handlers for the stop signals and restores the ones it found;
holding them ignored around it means a Ctrl-C that arrives after the torque-off (while the report
is printed) can neither kill the report nor change the exit code.
"""

from __future__ import annotations

import json
from argparse import Namespace
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from gaitrun.driver.bus_errors import unconfirmed_servos
from gaitrun.errors import GaitrunError
from gaitrun.messages import print_line, say, warning
from gaitrun.runner.experiment import Experiment, RunResult
from gaitrun.stop_signals import HeldStopSignals


def run_held(experiment: Experiment, port: str) -> tuple[RunResult, HeldStopSignals]:
    """``experiment.run(port)`` with the stop signals held off around it. They stay held, for the
    report, until the caller releases them; an exception releases them at once."""
    held = HeldStopSignals()
    try:
        return experiment.run(port), held
    except BaseException:
        held.release()
        raise


def cautions(result: RunResult, names: dict[int, str], err: Console) -> None:
    """The run's warnings, and every servo whose torque-off was not confirmed, named, with what to do."""
    for w in result.warnings:
        warning(w, err)
    if result.unconfirmed:
        err.print("[bold red]torque-off NOT confirmed:[/] " + escape(unconfirmed_servos(result.unconfirmed, names)),
                  highlight=False, soft_wrap=True)


def motion(robot, log_path: Path | None) -> tuple[str | None, dict | None]:
    """(the line, the JSON) of the run's streamed motion: :func:`tracking.mocap_run.analyze_run_dir`,
    the analysis `gaitrun analyze ROBOT RUN_DIR` prints, so the numbers are the same; (None, None)
    without mocap.csv; what keeps it from being analysed is the line."""
    from gaitrun.tracking.mocap_run import analyze_run_dir, has_mocap  # only a run with --mocap needs it

    if robot is None or log_path is None or not has_mocap(log_path):
        return None, None
    try:
        a, _, meta = analyze_run_dir(robot, log_path)
    except (GaitrunError, OSError, ValueError) as err:  # after the torque-off: said, never a traceback
        return f"motion capture: not analysed: {err}", {"error": str(err)}
    s = a.summary()
    bl, m = s["bl_per_cycle"], meta.get("mocap") or {}
    value = "n/a" if bl["mean"] is None else f"{bl['mean']:.4f}" + ("" if bl["sd"] is None else f" ± {bl['sd']:.4f}")
    offset = m.get("clock_offset_s")
    jitter = (m.get("arrival_delay_ms") or {}).get("p99")
    over = f"over {len(a.cycles)} cycle{'' if len(a.cycles) == 1 else 's'}"
    line = (f"motion capture: {value} BL/cycle {over} ({len(a.dropped)} dropped), "
            f"{m.get('frames', 0)} frames, NatNet clock offset {offset:+.3f} s, arrival jitter p99 "
            f"{jitter:.1f} ms (as `gaitrun analyze {robot.name} {log_path}`)") if isinstance(offset, (int, float)) \
        and isinstance(jitter, (int, float)) else f"motion capture: {value} BL/cycle {over}"
    return line, {"bl_per_cycle": bl, "cycles": len(a.cycles), "dropped": len(a.dropped),
                  "clock_offset_s": offset, "notes": list(a.notes)}


def report(result: RunResult, args: Namespace, console: Console, names: dict[int, str], robot=None) -> int:
    """The run's last lines: warnings, readback, unconfirmed torque-off (each servo named), the streamed
    motion's BL/cycle (``robot``: with --mocap), the ending (one line, also with --quiet; one JSON object
    with --json). Returns the run's exit code."""
    err = Console(stderr=True)
    cautions(result, names, err)
    if args.readback > 0 and not args.json:
        say(console, f"readback: {result.readback_reads} reads of ~{result.readback_asked:.0f} asked")
    motion_line, motion_json = motion(robot, result.log_path)
    if motion_line and not args.json and not getattr(args, "quiet", False):
        say(console, motion_line)
    s = result.stats
    where = f"log {result.log_path}" if result.log_path else "no run log: the port never opened"
    line = (f"{result.stop_reason}: {s.get('count', 0)} ticks, {s.get('skipped_fraction', 0):.2%} skipped, "
            f"lateness p99 {s.get('lateness_ms_p99', 0):.2f} ms, tick CPU p99 {s.get('tick_cpu_us_p99', 0):.0f} µs; "
            f"{where}")
    if args.json:
        print(json.dumps({"stop_reason": result.stop_reason, "exit_code": result.exit_code,
                          "log": str(result.log_path) if result.log_path else None, "ticks": s}
                         | ({"mocap": motion_json} if motion_json else {})))
    elif result.exit_code == 0:
        say(console, line, style="green")  # also with --quiet: the one line that says where the log is
    if result.exit_code != 0:
        label = "interrupted" if result.stop_reason == "interrupted" else "error"
        print_line(label, f"{result.stop_reason.removeprefix('error: ')} ({where})", err)
    return result.exit_code
