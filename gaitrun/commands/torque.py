"""`gaitrun torque ROBOT on|off [JOINTS]`: enable (holding where they are) or disable torque."""

from __future__ import annotations

import argparse

from rich.console import Console

from gaitrun import bench


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", metavar="ROBOT", help="shipped robot name (quadruped, hexapod, ...) or a YAML path")
    parser.add_argument("state", choices=("on", "off"), help="on: hold the present position; off: limp")
    parser.add_argument("joints", nargs="*", metavar="JOINT", help="joints (default: all)")
    bench.add_where_arguments(parser)
    bench.add_calibration_argument(parser)


def run(args: argparse.Namespace, console: Console) -> int:
    from gaitrun.driver.bus import Bus
    from gaitrun.joint_state import hold_here, select

    robot = bench.load(args)
    joints = select(robot, args.joints)
    on = args.state == "on"
    with bench.open_port(args, robot) as (port, _vb):
        bus = Bus(port, joints, robot.bus.baud_rate)
        with bus:
            bus.verify()
            if on:
                bus.configure()  # angle limits from the file, joint mode: the servo itself stays in range
                hold_here(bus, joints)
            bus.torque(on)  # read back: Torque Enable is what was asked
            if on:
                bus.set_servos([])  # leave torque on when the port closes (the only command that does)
    names = ", ".join(j.name for j in joints) if args.joints else f"all {len(joints)} joints"
    console.print(f"torque {args.state} ({names} of {robot.name}; read back)", highlight=False, markup=False)
    if on and args.dry_run:
        console.print("dry run: the virtual bus ends with this command", highlight=False)
    return 0
