"""What the bench commands (servo, setup, calibrate, torque, move, read, monitor, replay) share:
the port to use (``--port`` of an adapter or of an external ``gaitrun virtual-bus``, or
``--dry-run``: a virtual bus in this process, as ``gaitrun ROBOT --dry-run`` does), the robot
with its calibration, and prompts that read plain lines from stdin (scriptable in tests)."""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import sys
from pathlib import Path
from typing import Iterator

from rich.console import Console
from rich.markup import escape

from gaitrun.errors import GaitrunError


def add_where_arguments(parser: argparse.ArgumentParser, *, factory: bool = False) -> None:
    """``--port PATH`` or ``--dry-run`` (``--factory all|one``: the virtual bus holds factory-fresh servos)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--port", metavar="PATH",
                       help="serial port: an adapter (/dev/ttyUSB0) or a `gaitrun virtual-bus` pty "
                            "(default: the one U2D2/USB2Dynamixel plugged in)")
    where.add_argument("--dry-run", action="store_true", help="use simulated servos on a virtual bus in this process")
    if factory:
        parser.add_argument("--factory", choices=("all", "one"), default=None,
                            help="with --dry-run: the servos are factory-fresh (ID 1, factory baud rate), "
                                 "all connected or one at a time")


def add_robot_id_argument(parser: argparse.ArgumentParser) -> None:
    """``--robot-id ID``: which physical robot (replaces the robot file's ``robot_id:``)."""
    parser.add_argument("--robot-id", default=None, metavar="ID",
                        help="which physical robot this is, e.g. lab2 (default: the robot file's `robot_id:`); "
                             "its calibration is then ~/.config/gaitrun/calibration/<robot>-<ID>.yaml")


def add_calibration_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--calibration", type=Path, default=None, metavar="PATH",
                        help="calibration file to overlay (default: the robot file's `calibration:`, else "
                             "~/.config/gaitrun/calibration/<robot>[-<robot id>].yaml when it exists)")
    add_robot_id_argument(parser)


def load(args: argparse.Namespace):
    """The robot of ``args.robot`` with its calibration overlaid (``--calibration``, ``--robot-id``)."""
    from gaitrun.robots import load_robot

    return load_robot(args.robot, calibration=getattr(args, "calibration", None),
                      robot_id=getattr(args, "robot_id", None))


def state_file(kind: str, state_name: str, suffix: str) -> Path:
    """Per-user state of a bench command, e.g. ~/.config/gaitrun/setup/<robot>[-<robot id>].json
    (``state_name``: ``Robot.state_name``)."""
    from gaitrun.robots.calibration import config_home

    return config_home() / kind / f"{state_name}{suffix}"


@contextlib.contextmanager
def open_port(args: argparse.Namespace, robot=None, *, factory: str | None = None,
              faults=None) -> Iterator[tuple[str, object]]:
    """(port path, the in-process VirtualBus or None), with the stop signals raising
    :class:`~gaitrun.stop_signals.Stopped` until the block ends: every command that opens a port
    ends through its ``with Bus(...)`` (torque off, verified) on SIGTERM, SIGHUP and SIGQUIT as on
    Ctrl-C, and exits 128 + the signal's number. ``faults``: the virtual bus's (``--dry-run``)."""
    from gaitrun.stop_signals import raising

    with raising():
        if getattr(args, "dry_run", False):
            from gaitrun.driver.virtual import VirtualBus

            if robot is None:
                raise GaitrunError("--dry-run needs a robot to simulate")
            mode = factory or getattr(args, "factory", None)
            vb = VirtualBus.factory(robot, mode) if mode else VirtualBus.from_robot(robot, faults=faults)
            with vb:
                yield vb.port, vb
            return
        if getattr(args, "factory", None):
            raise GaitrunError("--factory describes the simulated servos: add --dry-run (or run `gaitrun virtual-bus "
                               "ROBOT --factory ...` and pass its --port)")
        yield the_port(getattr(args, "port", None)), None


def the_port(port: str | None) -> str:
    """``port``, else the single U2D2/USB2Dynamixel plugged in (its latency-timer advice shown);
    an error listing the candidates otherwise."""
    if port:
        return port
    from gaitrun.driver.bus_errors import PortError
    from gaitrun.driver.ports import latency_advice, list_ports
    from gaitrun.messages import warning

    found = list_ports()
    if len(found) == 1:
        advice = latency_advice(found[0].device, found[0].latency_ms)
        if advice:
            warning(advice)
        return found[0].device
    if not found:
        others = [p.device for p in list_ports(all_ports=True)]
        raise PortError("no U2D2/USB2Dynamixel adapter found; pass --port PATH (serial ports: "
                        f"{', '.join(others) or 'none'}; `gaitrun ports --all` lists them) or use --dry-run")
    raise PortError(f"several adapters found ({', '.join(p.device for p in found)}); choose one with --port")


def confirm_torque(console: Console, summary: str, question: str = "Enable torque and start?") -> bool:
    """The one question before torque goes on for real hardware (run, replay, campaign): the
    summary, then ``question [y/N]`` answered on a terminal. Without a terminal it refuses (a piped
    "y" is not a person watching the robot): pass --yes to run unattended."""
    if not sys.stdin.isatty():
        raise GaitrunError("real hardware and no terminal to confirm on: pass --yes to run unattended")
    console.print(summary, highlight=False, markup=False)
    return confirm(console, f"{question} (Ctrl-C aborts)")


SIGNAL_SLICE_S = 0.1  # how long a prompt waits at a time for the line (a stop signal is handled between)


def _answer_line(fd: int) -> str:
    """The next line on ``fd`` (a terminal or a script's pipe), waited for in SIGNAL_SLICE_S
    slices; "" at end of input. A stop signal is handled by Python in the main thread, but the
    kernel may hand it to another thread of the process (numpy's OpenBLAS starts one): a read
    blocked in the main thread then goes on, and a Ctrl-C or SIGTERM at the prompt did nothing
    until a line came. Between slices the signal's handler runs. The line is read from the
    descriptor itself, a terminal's line per read and a pipe's byte by byte, so the lines a script
    sent ahead stay for the next question (sys.stdin's buffer would swallow them)."""
    per_read = 4096 if os.isatty(fd) else 1
    line = b""
    while not line.endswith(b"\n"):
        while not select.select([fd], [], [], SIGNAL_SLICE_S)[0]:
            pass
        chunk = os.read(fd, per_read)
        if not chunk:
            break
        line += chunk
    return line.decode(errors="replace")


def warn_torque_found_on(bus, names: dict[int, str], what: str = "") -> list[int]:
    """Say which servos already hold torque (a killed command leaves it on); returns their IDs."""
    from gaitrun.driver.bus_errors import holding_torque
    from gaitrun.messages import warning

    on = [i for i, v in bus.read_torque().items() if v]
    if on:
        warning(holding_torque(on, names) + (f"; {what}" if what else ""))
    return on


def release_notice(names: dict[int, str], console: Console | None = None):
    """``Bus.configure(before_release=...)``: say, before it happens, which servos go limp."""
    from gaitrun.driver.bus_errors import releasing
    from gaitrun.messages import warning

    def notice(ids: list[int]) -> None:
        warning(releasing(ids, names), console)

    return notice


def release(bus, names: dict[int, str]) -> None:
    """Torque off on every servo of ``bus``, sent to all that answer, retried and read back per
    servo (Bus.disable_torque); TorqueOffUnconfirmed naming each servo that is not confirmed off."""
    from gaitrun.driver.bus_errors import TorqueOffUnconfirmed

    unconfirmed = bus.disable_torque()
    if unconfirmed:
        raise TorqueOffUnconfirmed(bus.port_name, unconfirmed, names)


def ask(console: Console, question: str) -> str:
    """One line from stdin after printing ``question`` (EOF: an error, never a silent default)."""
    console.print(question, end=" ", highlight=False)
    try:
        fd = sys.stdin.fileno()
    except (AttributeError, OSError):  # not a file (a notebook's or a test's stdin): nothing to wait on
        line = sys.stdin.readline()
    else:
        line = _answer_line(fd)
    if not line:
        raise GaitrunError(f"no answer to {question.strip()!r}: stdin closed")
    if not sys.stdin.isatty():
        console.print(line.rstrip("\n"), highlight=False)  # echo what a script answered
    return line.strip()


def confirm(console: Console, question: str, yes: bool = False) -> bool:
    """``question [y/N]``; True with ``--yes``."""
    if yes:
        return True
    return ask(console, escape(f"{question} [y/N]")).lower() in ("y", "yes")  # literal: [y/N] is not markup
