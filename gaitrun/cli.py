"""The ``gaitrun`` command: a thin dispatcher over ``gaitrun.commands.<name>`` modules.

A command is one entry in :data:`COMMANDS` (its name and one-line help) plus a module
``gaitrun/commands/<name>.py`` (dashes become underscores) that defines ``add_arguments(parser)``
and ``run(args, console) -> int``. Only the module of the command being run is imported, so
``gaitrun --help`` starts in a few tens of milliseconds. ``gaitrun ROBOT …`` (no sub-command)
means ``gaitrun run ROBOT …``. A :class:`~gaitrun.errors.GaitrunError` becomes one red line on
stderr and its exit code; so do a bad argument (exit 2, with "did you mean"), a file the OS
refuses and a missing plotting library: the user never sees a traceback.
``GAITRUN_LOG=debug`` (or info, warning) sends the library's log to stderr, e.g. every packet
the driver writes and reads.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import sys
from types import ModuleType

from gaitrun import __version__
from gaitrun.errors import GaitrunError, suggest
from gaitrun.messages import error, print_line, warnings_as_lines

# To add a command: one line here (order is the order shown in --help) and its module in gaitrun/commands/
# (add_arguments may set parser.epilog, the longer text of --help); then regenerate the reference:
# python -m gaitrun.reference > docs/commands.md (tests/test_docs.py compares the two).
COMMANDS: dict[str, str] = {
    "run": "run a gait on the robot: ramp in, stream N cycles at a fixed rate, ramp out, torque off",
    "show": "print a gait's footfall diagram, parameters and joint ranges",
    "table": "write the gait table (phase_c, phase_b, joint angles, contacts) as CSV",
    "check": "validate a robot YAML file and print its joints, IDs and models",
    "predict": "predict a gait's displacement per cycle (BL/cycle) and static stability (geometric mechanics)",
    "map": "map static stability and BL/cycle (straight back, GM coordination) over D x Phi_lat",
    "heightmap": "draw the forward height function on the (phase_c, phase_b) torus with the optimal gait path",
    "scan": "find the servos on a port (both protocols): ID, model, voltage, temperature, errors",
    "ports": "list U2D2 / USB2Dynamixel adapters and check their latency timers",
    "virtual-bus": "simulate a robot's servos behind a pseudo-terminal (prints `port: PATH`, serves until Ctrl-C)",
    "virtual-mocap": "a virtual Motive: stream the model's predicted walk over NatNet on 127.0.0.1 (until Ctrl-C)",
    "analyze": "per-cycle displacement (BL/cycle), drift, yaw and roll/pitch of a robot in a Motive take",
    "inspect": "show a Motive CSV take's metadata and assets (type, name, columns, frames present)",
    "fit": "estimate D, Phi_lat (eq. 3 fits of the shoulders) and phi_bc from joint-angle trajectories",
    "servo": "find servos at every baud rate on both protocols; change one's ID or baud rate; reboot; factory reset",
    "campaign": "run a campaign of trials (one run log each); analyse it against its Motive takes (Fig. 6 style)",
    "setup": "give a robot's factory-fresh servos the file's IDs and baud rate, one joint at a time",
    "calibrate": "pose the robot in its neutral pose (torque off) and write its zero offsets to its calibration file",
    "torque": "enable (holding the present position) or disable torque on a robot's joints",
    "move": "move one joint to an angle within its limits along a speed-limited ramp",
    "read": "read each joint's present angle (joint frame) and raw ticks",
    "monitor": "a live table of every joint: angle, goal, load, temperature, voltage, hardware errors, moving",
    "replay": "stream a run's recorded ticks again through the runner (ramps, safety, a new run log)",
    "plot": "draw a run: commanded vs read back per joint, tracking error, footfall strip, lateness",
}
DEFAULT_COMMAND = "run"
TOP_LEVEL_OPTIONS = ("-h", "--help", "--version")
_CHOICE = re.compile(r"invalid choice: '(?P<word>[^']*)' \(choose from (?P<choices>.*)\)")


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that reports a bad argument as one line (exit 2), no usage dump, with a
    "did you mean" for a misspelled choice."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        m = _CHOICE.search(message)
        if m:
            message += suggest(m["word"], re.findall(r"'([^']*)'", m["choices"]))
        elif message.startswith("the following arguments are required: ROBOT"):
            from gaitrun.robots.loader import list_robots

            example = "gaitrun hexapod --D 0.5 --phi 0.3 --dry-run" if self.prog == f"gaitrun {DEFAULT_COMMAND}" \
                else f"{self.prog} hexapod ..."
            message = (f"which robot? the robot comes first, e.g. `{example}` (shipped robots: "
                       f"{', '.join(list_robots())}; or a YAML path)")
        error(f"{self.prog}: {message}")
        raise SystemExit(2)


def load_command(name: str) -> ModuleType:
    """The module of command ``name`` (``virtual-bus`` -> ``gaitrun.commands.virtual_bus``)."""
    return importlib.import_module(f"gaitrun.commands.{name.replace('-', '_')}")


def build_parser(command: str | None = None) -> tuple[argparse.ArgumentParser, ModuleType | None]:
    """The parser with every command listed; only ``command``'s module is imported and its arguments added."""
    parser = _ArgumentParser(
        prog="gaitrun",
        description="Drive multi-legged Dynamixel robots with Hildebrand/GM gaits; analyse OptiTrack takes.",
        epilog="`gaitrun ROBOT --D 0.5 --phi 0.3 --dry-run` runs a gait on the virtual bus.",
    )
    parser.add_argument("--version", action="version", version=f"gaitrun {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_ArgumentParser)
    module = None
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            module = load_command(name)
            module.add_arguments(p)
    return parser, module


def negative_values_joined(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--forward-axis -Z`` -> ``--forward-axis=-Z``: a value that starts with '-' (and is no option of
    the command) is given to an option that takes one value, so negative values need no '='."""
    command, depth = parser, 0
    while True:  # the (sub-)command parser the words name: `campaign analyze` has one inside another
        subs = next((a for a in command._actions if isinstance(a, argparse._SubParsersAction)), None)
        if subs is None or depth >= len(argv) or argv[depth] not in subs.choices:
            break
        command, depth = subs.choices[argv[depth]], depth + 1
    if command is parser:
        return argv
    takes_value = {o for a in command._actions if a.option_strings and a.nargs is None and a.const is None
                   for o in a.option_strings}
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if tok in takes_value and nxt is not None and nxt.startswith("-") and len(nxt) > 1 \
                and nxt.split("=")[0] not in command._option_string_actions:
            out.append(f"{tok}={nxt}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _unknown_command(word: str) -> str | None:
    """The message for a misspelled sub-command (``gaitrun scna``), or None when ``word`` may
    be a robot (a shipped name or a path) for the default ``run`` command."""
    hint = suggest(word, COMMANDS, cutoff=0.7)
    if not hint:
        return None
    from gaitrun.robots.loader import is_path, list_robots

    if is_path(word) or word.lower() in {r.lower() for r in list_robots()}:
        return None
    return f"unknown command {word!r}{hint}; commands: {', '.join(COMMANDS)} (`gaitrun ROBOT ...` runs a gait)"


def _unknown_arguments(extra: list[str], parser: argparse.ArgumentParser) -> str:
    """``unrecognized arguments: --bdy rule (did you mean '--body'?)``."""
    known = [o for a in parser._actions for o in a.option_strings]
    word = next((w for w in extra if w.startswith("-")), extra[0]).split("=", 1)[0]
    hint = suggest(word, known) if word.startswith("-") else ""
    return f"{parser.prog}: unrecognized argument{'s' if len(extra) > 1 else ''}: {' '.join(extra)}{hint}"


LOG_ENV = "GAITRUN_LOG"
LOG_LEVELS = ("debug", "info", "warning", "error")


def _configure_logging() -> str | None:
    """``GAITRUN_LOG=<level>``: the gaitrun loggers to stderr at that level; the error for an unknown level."""
    level = os.environ.get(LOG_ENV, "").strip().lower()
    if not level:
        return None
    if level not in LOG_LEVELS:
        return f"{LOG_ENV}={level!r} is not a log level: use one of {', '.join(LOG_LEVELS)}"
    import logging  # only when GAITRUN_LOG asks: a command that never touches the bus needs no logging

    root = logging.getLogger("gaitrun")
    root.setLevel(level.upper())
    if not any(getattr(h, "gaitrun_cli", False) for h in root.handlers):  # main() called again in-process
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
        handler.gaitrun_cli = True
        root.addHandler(handler)
    return None


def one_blas_thread() -> None:
    """Ask numpy's OpenBLAS for one thread, unless the user set its variable (it is read once,
    when numpy loads, so a notebook that already imported numpy keeps its threads). The model's
    matrices are a few rows each and map's cells run in processes, so a second BLAS thread only
    spins: on a 2-core bench computer it took ~100 ms of CPU per command (numpy's import alone:
    0.23 s against 0.13) and competed with the runner's ticks and the virtual bus for the cores.
    Processes a command starts (map's workers, a dry run's virtual bus) inherit it."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv: list[str] | None = None) -> int:
    one_blas_thread()
    argv = list(sys.argv[1:] if argv is None else argv)
    problem = _configure_logging()
    if problem:
        error(problem)
        return 2
    if argv and not argv[0].startswith("-") and argv[0] not in COMMANDS:
        message = _unknown_command(argv[0])
        if message:
            error(f"gaitrun: {message}")
            return 2
        argv.insert(0, DEFAULT_COMMAND)
    elif argv and argv[0] not in TOP_LEVEL_OPTIONS and argv[0].split("=")[0] not in TOP_LEVEL_OPTIONS \
            and argv[0].startswith("-"):
        argv.insert(0, DEFAULT_COMMAND)  # `gaitrun --dry-run hexapod`, or the robot forgotten: run's own message
    parser, module = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args, extra = parser.parse_known_args(negative_values_joined(parser, argv))
    if extra:
        subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        error(_unknown_arguments(extra, subs.choices.get(args.command, parser)))
        return 2
    if module is None:
        parser.print_help()
        return 2
    from rich.console import Console

    try:
        with warnings_as_lines():
            return int(module.run(args, Console()) or 0)
    except GaitrunError as err:
        error(str(err))
        return err.exit_code
    except KeyboardInterrupt as stop:  # a stop signal (gaitrun.stop_signals): 128 + its number
        from gaitrun.stop_signals import described, exit_code, interrupt_name

        name = interrupt_name(stop)
        with contextlib.suppress(OSError):  # after a hang-up the terminal may be gone
            print_line("interrupted", f"stopped by {described(name)}")
        return exit_code(name)
    except BrokenPipeError:
        return 0
    except ModuleNotFoundError as err:
        if err.name and err.name.split(".")[0] == "matplotlib":
            error("plots need matplotlib, which is not installed: pip install matplotlib (or "
                  "pip install 'gaitrun[plot]'), or leave out the plot option")
            return 1
        raise
    except OSError as err:  # a file or folder the OS refused (missing folder, read-only place, ...)
        error(f"{err.filename or 'file'}: {err.strerror or err} (check the path and that you may write there)")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
