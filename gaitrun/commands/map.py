"""`gaitrun map`: the paper's Fig. 5 for one robot over D x Phi_lat (CSV + PNG heat maps)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from gaitrun.errors import ArgumentError
from gaitrun.figures import plot_map
from gaitrun.gaits.mechanics.maps import D_RANGE, compute_map, write_csv
from gaitrun.messages import print_line, say
from gaitrun.options import add_ground_argument, add_robot_argument, add_sweep_arguments, sweep_jobs
from gaitrun.paths import writable_folder
from gaitrun.robots import load_robot
from gaitrun.robots.ground_overlay import apply_overlay

if TYPE_CHECKING:  # rich and the heavy modules load when the command runs (issue 26)
    from rich.console import Console


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "The paper's Fig. 5: a CSV (with gm's yaw per cycle and the clamped and aliased cells) and PNG "
        "heat maps.")
    add_robot_argument(parser)
    add_ground_argument(parser)
    parser.add_argument("--grid", type=int, default=21, metavar="N",
                        help=f"N x N cells: D from {D_RANGE[0]} to {D_RANGE[1]}, Phi_lat = k/N (default 21)")
    parser.add_argument("-o", "--output", "--out", type=Path, default=Path("."), metavar="DIR",
                        help="folder for ROBOT_map.csv and ROBOT_map.png (default: the current folder)")
    add_sweep_arguments(parser)
    parser.add_argument("--no-plot", action="store_true", help="write the CSV only")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def run(args: argparse.Namespace, console: Console) -> int:
    from rich.markup import escape
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    if not 2 <= args.grid <= 201:
        raise ArgumentError(f"--grid must be within 2..201, got {args.grid}")
    jobs = sweep_jobs(args)
    robot = apply_overlay(load_robot(args.robot), args.ground)
    out = writable_folder(args.output, "--output")
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False, disable=args.json) as bar:
        task = bar.add_task(f"{robot.name} {args.grid}x{args.grid}", total=args.grid * args.grid)
        result = compute_map(robot, n=args.grid, jobs=jobs, scheduler=args.scheduler,
                             progress=lambda done, total: bar.update(task, completed=done))
    csv_path = out / f"{robot.name}_map.csv"
    with open(csv_path, "w", newline="") as fh:
        write_csv(result, fh)
    png = None if args.no_plot else out / f"{robot.name}_map.png"
    if png is not None:
        plot_map(result, png)
    cells = args.grid * args.grid
    bad = int((~result.converged).sum())
    if args.json:
        print(json.dumps({"csv": str(csv_path), "png": None if png is None else str(png), "cells": cells,
                          "seconds": result.seconds, "jobs": args.jobs, "scheduler": args.scheduler,
                          "unconverged": bad,
                          "notes": list(result.notes())}))
        return 0
    say(console, f"wrote {csv_path}")
    if png is not None:
        say(console, f"wrote {png}")
    for note in result.notes():
        print_line("note", note, console)
    where = f"on the Dask cluster at {escape(args.scheduler)}" if args.scheduler else f"with {args.jobs} job(s)"
    console.print(f"{cells} cells in {result.seconds:.1f} s {where} "
                  f"({result.seconds / cells * 1000:.0f} ms per cell)"
                  + (f"; [yellow]{bad} cells had unconverged balances[/]" if bad else ""))
    return 0
