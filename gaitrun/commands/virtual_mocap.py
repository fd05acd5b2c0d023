"""`gaitrun virtual-mocap ROBOT`: a virtual Motive serving NatNet on 127.0.0.1 until interrupted.

The robot's rigid body walks as ``predict`` says for the gait (--D, --phi, --body, --freq as a
run takes them); :func:`recorder_for` is the same server started in-process by
``gaitrun ROBOT --dry-run --mocap virtual``, walking only while the run's gait stage does.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, Iterator

from gaitrun.errors import GaitrunError
from gaitrun.options import add_gait_arguments, gait_from_args

if TYPE_CHECKING:  # rich and the heavy modules load when the command runs (issue 26)
    from rich.console import Console

    from gaitrun.runner.mocap_recorder import MocapRecorder
    from gaitrun.tracking.virtual_motive import Options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = ("Serves unicast NatNet 4.1 on 127.0.0.1 only: the command port answers connect and "
                     "model-definition requests, frames go to every client that connected. The body walks "
                     "from the first client's connect (with --dry-run --mocap virtual: during the gait only).")
    add_gait_arguments(parser)
    parser.add_argument("--port", type=int, default=1510, help="command port on 127.0.0.1 (default 1510; 0 = any free)")
    add_mocap_fault_arguments(parser, alone=True)


def add_mocap_fault_arguments(parser: argparse.ArgumentParser, alone: bool = False) -> None:
    """The virtual Motive's options; ``alone`` (virtual-mocap) also names them --rate and --latency,
    which a run's own options (setpoint rate, the virtual bus's latency) take otherwise."""
    g = parser.add_argument_group("virtual Motive", "the simulated motion capture (virtual-mocap, or --mocap virtual)")
    g.add_argument("--mocap-rate", *(["--rate"] if alone else []), dest="mocap_rate", type=float, default=120.0, metavar="HZ", help="frames per second: 120 or 240")
    g.add_argument("--noise", type=float, default=0.0, metavar="MM", help="Gaussian position noise, mm (SD)")
    g.add_argument("--drop", type=float, default=0.0, metavar="P", help="probability a frame is lost")
    g.add_argument("--mocap-latency", *(["--latency"] if alone else []), dest="mocap_latency", type=float, default=0.0, metavar="MS", help="send every frame MS after its capture")
    g.add_argument("--clock-offset", type=float, default=0.0, metavar="S",
                   help="add S seconds to NatNet's timestamps (Motive's clock off the host's)")
    g.add_argument("--mocap-stop-after", type=int, default=None, metavar="N",
                   help="fall silent after N frames (Motive stopped mid-run)")
    g.add_argument("--mocap-swap-every", type=int, default=None, metavar="N",
                   help="send frame N, 2N, ... after the frame that follows it (frames out of order)")
    g.add_argument("--mocap-untracked-at", type=int, default=None, metavar="N",
                   help="from the walk's frame N (0: its first) the rigid body is untracked for "
                        "--mocap-untracked-for seconds")
    g.add_argument("--mocap-untracked-for", type=float, default=0.5, metavar="S",
                   help="how long the rigid body is untracked (default 0.5 s)")


def mocap_options(args: argparse.Namespace) -> Options:
    from gaitrun.tracking.virtual_motive import RATES_HZ, Options

    if args.mocap_rate not in RATES_HZ:
        raise GaitrunError(f"--mocap-rate must be 120 or 240 (Motive's streaming rates), got {args.mocap_rate:g}")
    if args.noise < 0:
        raise GaitrunError(f"--noise must be 0 or more mm, got {args.noise:g}")
    if not 0 <= args.drop < 1:
        raise GaitrunError(f"--drop must be a probability in [0, 1), got {args.drop:g}")
    if args.mocap_latency < 0:
        raise GaitrunError(f"--mocap-latency must be 0 or more ms, got {args.mocap_latency:g}")
    if args.mocap_stop_after is not None and args.mocap_stop_after < 0:
        raise GaitrunError(f"--mocap-stop-after must be 0 or more frames, got {args.mocap_stop_after}")
    if args.mocap_swap_every is not None and args.mocap_swap_every < 2:
        raise GaitrunError(f"--mocap-swap-every must be 2 or more frames, got {args.mocap_swap_every}")
    if args.mocap_untracked_at is not None and args.mocap_untracked_at < 0:
        raise GaitrunError(f"--mocap-untracked-at must be a frame number, 0 or more, got {args.mocap_untracked_at}")
    if not args.mocap_untracked_for > 0:
        raise GaitrunError(f"--mocap-untracked-for must be more than 0 s, got {args.mocap_untracked_for:g}")
    return Options(rate_hz=args.mocap_rate, noise_mm=args.noise, drop=args.drop, latency_ms=args.mocap_latency,
                   clock_offset_s=args.clock_offset, stop_after=args.mocap_stop_after,
                   swap_every=args.mocap_swap_every, untracked_at=args.mocap_untracked_at,
                   untracked_s=args.mocap_untracked_for)


def recorder_for_run(args: argparse.Namespace, robot, gait) -> contextlib.AbstractContextManager[MocapRecorder | None]:
    """The run's motion capture from ``--mocap HOST[:PORT]`` or ``--mocap virtual`` (see :func:`recorder_for`)."""
    return recorder_for(args.mocap, robot, gait, args.cycles, dry_run=args.dry_run, rigid_body=args.rigid_body,
                        options=mocap_options(args) if args.mocap == "virtual" else None)


def check_mocap(mocap: str | None, dry_run: bool, where: str = "--mocap") -> None:
    """Refuse ``virtual`` outside a dry run and a malformed HOST[:PORT], before anything runs."""
    if mocap is None:
        return
    if mocap != "virtual":
        from gaitrun.tracking.natnet_client import parse_address

        parse_address(mocap)
    elif not dry_run:
        raise GaitrunError(f"{where} virtual simulates the motion capture of a dry run: add --dry-run "
                           f"(or run `gaitrun virtual-mocap ROBOT` and give {where} 127.0.0.1)")


@contextlib.contextmanager
def recorder_for(mocap: str | None, robot, gait, cycles: int, *, dry_run: bool, rigid_body: str | None = None,
                 options: Options | None = None) -> Iterator[MocapRecorder | None]:
    """A run's motion capture: Motive at ``mocap`` (HOST[:PORT]), or ``virtual`` (a virtual Motive in
    this process walking the gait's prediction, dry runs only), or None; the recorder analyses the
    frames live as ``analyze RUN_DIR`` will (the gait's frequency and ``cycles``)."""
    if mocap is None:  # before the imports: a run without motion capture loads none of it (nor scipy)
        yield None
        return
    from gaitrun.runner.mocap_recorder import MocapRecorder
    from gaitrun.tracking.mocap_run import StreamedAnalysis
    from gaitrun.tracking.natnet_client import parse_address
    from gaitrun.tracking.virtual_motive import Options, VirtualMotive, walk_for

    rigid_body = rigid_body or robot.tracking.rigid_body or robot.name
    check_mocap(mocap, dry_run)
    analysis = StreamedAnalysis.of(robot, gait.freq_hz, cycles, rigid_body=rigid_body)
    if mocap != "virtual":
        host, port = parse_address(mocap)
        yield MocapRecorder(host, port, rigid_body, time.monotonic, analysis=analysis)
        return
    walk, _ = walk_for(robot, gait)
    with VirtualMotive(rigid_body, walk, options or Options(), forward=robot.tracking.forward_axis,
                       up=robot.tracking.up_axis) as vm:
        yield MocapRecorder("127.0.0.1", vm.port, rigid_body, time.monotonic, on_gait_start=vm.walk_between,
                            label=f"virtual Motive (127.0.0.1:{vm.port})", analysis=analysis)


def run(args: argparse.Namespace, console: Console) -> int:
    from rich.console import Console

    from gaitrun.tracking.virtual_motive import VirtualMotive, walk_for

    robot, gait = gait_from_args(args)
    walk, p = walk_for(robot, gait)
    options = mocap_options(args)
    if not 0 <= args.port < 65536:
        raise GaitrunError(f"--port must be 0-65535, got {args.port}")
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    rigid_body = robot.tracking.rigid_body or robot.name
    try:
        try:
            vm = VirtualMotive(rigid_body, walk, options, port=args.port, forward=robot.tracking.forward_axis,
                               up=robot.tracking.up_axis)
        except OSError as err:
            raise GaitrunError(f"--port {args.port}: {err.strerror} (another virtual Motive? --port 0 picks a free one)") \
                from None
        with vm:
            print(f"natnet: 127.0.0.1:{vm.port}", flush=True)
            err = Console(stderr=True)
            err.print(f"{robot.name}: rigid body {rigid_body!r} walking {p.bl_per_cycle:.4f} BL/cycle at "
                      f"{gait.freq_hz:g} Hz (predict, D={gait.D:g} phi={gait.phi:g}), {options.rate_hz:g} frames/s; "
                      "Ctrl-C stops", highlight=False, soft_wrap=True, markup=False)
            started = False
            while not stop.wait(0.1):
                if not started and vm.stats.clients:
                    vm.walk_between(time.monotonic(), None)
                    started = True
            err.print(f"stopped: {vm.stats.frames} frames, {vm.stats.sent} sent to {len(vm.stats.clients)} client(s)",
                      highlight=False, markup=False)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    sys.stdout.flush()
    return 0
