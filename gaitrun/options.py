"""Command-line options shared by the commands that build a gait (run, show, table, predict), and
by those that sweep the model (map, campaign fit-model, campaign suggest)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from gaitrun.errors import ArgumentError
from gaitrun.gaits import BodyMode, Gait, make_gait
from gaitrun.gaits.parameters import parse_fraction, parse_radians
from gaitrun.robots import Robot, load_robot


def fraction(text: str) -> float:
    """argparse type: :func:`~gaitrun.gaits.parameters.parse_fraction`."""
    try:
        return parse_fraction(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def radians(text: str) -> float:
    """argparse type: :func:`~gaitrun.gaits.parameters.parse_radians`."""
    try:
        return parse_radians(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_robot_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", metavar="ROBOT", help="shipped robot name (quadruped, hexapod, ...) or a YAML path")


def add_ground_argument(parser: argparse.ArgumentParser) -> None:
    """--ground FILE: a ground overlay written by `campaign fit-model` (robots.ground_overlay)."""
    parser.add_argument("--ground", type=Path, default=None, metavar="FILE",
                        help="ground parameters fitted by `campaign fit-model` (an overlay; the robot file is unchanged)")


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """--jobs K --scheduler ADDRESS: where a sweep's model cells run (``gaits.mechanics.executors``);
    :func:`sweep_jobs` checks them."""
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="K",
                        help="worker processes (default: all cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the cells on the Dask cluster whose scheduler is at ADDRESS (e.g. "
                             "tcp://10.0.0.5:8786) instead of local processes; needs pip install \"gaitrun[cluster]\" "
                             "here and gaitrun on the workers")


def sweep_jobs(args: argparse.Namespace) -> int:
    """``--jobs``, checked (one-line error): the same for every sweep."""
    if args.jobs < 1:
        raise ArgumentError(f"--jobs must be at least 1, got {args.jobs}")
    return args.jobs


def add_robot_and_file(parser: argparse.ArgumentParser, file_metavar: str, file_help: str, required: bool) -> None:
    """``ROBOT FILE`` positionals, the robot optional where ``required`` is False; ``--robot``
    still works (``FILE --robot ROBOT``). :func:`robot_and_file` sorts them out."""
    parser.add_argument("first", metavar="ROBOT" if required else "[ROBOT]",
                        help="shipped robot name (quadruped, hexapod, ...) or a YAML path")
    parser.add_argument("second", metavar=file_metavar, nargs="?", help=file_help)
    parser.add_argument("--robot", dest="robot_option", metavar="ROBOT", default=None,
                        help="the robot, as an option (same as the ROBOT positional)")
    parser.set_defaults(_robot_required=required, _file_metavar=file_metavar)


def robot_and_file(args: argparse.Namespace) -> tuple[str | None, str]:
    """(robot or None, file) from ``ROBOT FILE``, ``FILE --robot ROBOT`` or (robot optional) ``FILE``."""
    if args.robot_option is not None:
        if args.second is not None:
            raise ArgumentError(f"give the robot once: ROBOT {args._file_metavar} or {args._file_metavar} --robot ROBOT")
        return args.robot_option, args.first
    if args.second is not None:
        return args.first, args.second
    if args._robot_required:
        raise ArgumentError(f"which robot? give it first: ROBOT {args._file_metavar} (e.g. hexapod {args.first})")
    return None, args.first


def add_gait_parameters(parser: argparse.ArgumentParser) -> None:
    """ROBOT --D --phi (the Hildebrand parameters; defaults from the robot file)."""
    add_robot_argument(parser)
    parser.add_argument("--D", "--d", dest="D", type=fraction, default=None, metavar="D",
                        help="duty factor in (0, 1) (default: the robot file's)")
    parser.add_argument("--phi", type=fraction, default=None, metavar="PHI",
                        help="lateral phase lag in [0, 1) (default: the robot file's)")


def add_body_arguments(parser: argparse.ArgumentParser) -> None:
    """--body --phase-offset (body-leg coordination)."""
    parser.add_argument("--body", choices=BodyMode.choices(), default=None,
                        help="body-leg coordination: none (straight back), rule (legged: (phi-1/2)pi; sidewinder: pi(phi+1/2-D)), gm "
                             "(geometric mechanics optimum); default: the robot file's")
    parser.add_argument("--phase-offset", type=radians, default=None, metavar="RAD",
                        help="explicit body-leg phase offset phi_0 in rad (phase_b = phase_c + phi_0)")


def add_gait_arguments(parser: argparse.ArgumentParser) -> None:
    """Everything that builds a gait to command: parameters, coordination, --freq, --allow-clamp."""
    add_gait_parameters(parser)
    add_body_arguments(parser)
    parser.add_argument("--freq", type=float, default=None, metavar="HZ", help="gait frequency (default: robot file)")
    parser.add_argument("--allow-clamp", action="store_true",
                        help="clamp setpoints beyond the joint limits instead of refusing (clamping is reported)")


def gait_from_args(args: argparse.Namespace) -> tuple[Robot, Gait]:
    from gaitrun.gaits.mechanics.gm_coordination import resolve_coordination  # the model: not for the parsers

    robot = load_robot(args.robot, robot_id=getattr(args, "robot_id", None))
    coordination = resolve_coordination(robot, args.D, args.phi, args.body, args.phase_offset)
    gait = make_gait(robot, D=args.D, phi=args.phi, coordination=coordination, freq_hz=args.freq,
                     allow_clamp=args.allow_clamp)
    return robot, gait
