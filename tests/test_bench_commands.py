"""`gaitrun torque|move|read|monitor` against the virtual bus: limits, ramps, read-back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitrun.cli import main
from gaitrun.driver.virtual import VirtualBus
from gaitrun.errors import GaitrunError
from gaitrun.robots import load_robot
from gaitrun.runner.joint_state import load_text, ramp_to

X_ROBOT = Path(__file__).parent / "fixtures" / "robots" / "quadruped_x.yaml"


@pytest.fixture
def quad():
    robot = load_robot("quadruped")
    with VirtualBus.from_robot(robot) as vb:
        yield robot, vb


def test_move_respects_limits_and_ramps_within_the_speed(quad, capsys):
    robot, vb = quad
    joint, servo = robot.joint("L1.shoulder"), vb.servo(2)
    assert main(["move", "quadruped", "L1.shoulder", "75", "--port", vb.port]) == 1  # limits -60..60
    assert "outside its limits -60..60" in capsys.readouterr().err
    assert not servo.goal_log and not servo.torque_enabled  # nothing sent
    assert main(["move", "quadruped", "L1.shoulder", "40", "--speed", "50", "--port", vb.port]) == 0
    log = np.array(servo.goal_log)  # (time, goal tick) of every goal written
    angles = joint.to_deg(log[:, 1])
    assert angles[-1] == pytest.approx(40, abs=0.3) and angles.min() >= -0.2
    assert np.all(np.diff(angles) >= -0.2)  # one way, no overshoot
    assert servo.read("moving_speed") == round(50 / 6 / 0.111)  # the servo itself capped at 50 deg/s
    assert joint.to_deg(servo.present_position) == pytest.approx(40, abs=0.5)
    assert not servo.torque_enabled  # default: torque off after the move
    assert main(["move", "quadruped", "L1.shoulder", "-10", "--hold", "--port", vb.port]) == 0
    assert servo.torque_enabled and joint.to_deg(servo.goal_position) == pytest.approx(-10, abs=0.3)


def test_read_reports_joint_frame_angles_and_ticks(quad, capsys):
    robot, vb = quad
    vb.servo(3).turn_by_hand(400)  # R1.lift, direction -1
    assert main(["read", "quadruped", "R1.lift", "body1", "--port", vb.port, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0] == {"name": "R1.lift", "id": 3, "ticks": 400,
                       "angle_deg": round(-(400 - 512) * 300 / 1024, 3)}  # +32.8 deg: up on the right side
    assert rows[1]["ticks"] == 512 and rows[1]["angle_deg"] == 0


def test_torque_on_holds_where_it_is_and_off_releases(quad, capsys):
    robot, vb = quad
    vb.servo(5).turn_by_hand(600)
    assert main(["torque", "quadruped", "on", "L2.lift", "--port", vb.port]) == 0
    assert vb.servo(5).torque_enabled and vb.servo(5).goal_position == 600  # no jump to a stale goal
    assert not vb.servo(6).torque_enabled
    assert main(["torque", "quadruped", "off", "--port", vb.port]) == 0
    assert not any(s.torque_enabled for s in vb.servos)
    vb.servo(1).turn_by_hand(900)  # L1.lift at +113 deg, beyond +60
    assert main(["torque", "quadruped", "on", "--port", vb.port]) == 1
    assert "outside its limits" in capsys.readouterr().err and not vb.servo(1).torque_enabled


def test_monitor_prints_rows_when_piped(quad, capsys):
    robot, vb = quad
    vb.inject_hardware_error(10, "overheating")
    assert main(["monitor", "quadruped", "--port", vb.port, "--count", "2", "--rate", "20"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["t_s", "joint", "id", "angle_deg", "goal_deg", "load", "temp_c", "voltage_v",
                                "errors", "moving", "torque"]
    assert len(lines) == 1 + 2 * len(robot.joints)
    body = [ln.split() for ln in lines[1:] if ln.split()[1] == "body1"]
    assert len(body) == 2 and body[0][8] == "overheating" and int(body[0][6]) > 70  # AX-12A limit 70 C


def test_monitor_json_lines_and_x_series_current(capsys):
    robot = load_robot(X_ROBOT)
    with VirtualBus.from_robot(robot) as vb:
        assert main(["monitor", str(X_ROBOT), "body1", "--port", vb.port, "--count", "1", "--json"]) == 0
    (row,) = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    assert row["name"] == "body1" and row["voltage_v"] == 12.0 and row["load"] == 0.0 and row["moving"] is False
    assert row["load_unit"] == "mA" and isinstance(row["angle_deg"], float)
    assert load_text(robot.joint("L1.lift").servo, 0xFFFF - 99) == "-10.0%"  # XL430: signed 0.1 %
    assert load_text(load_robot("quadruped").joint("L1.lift").servo, 0x400 | 512) == "-50.0%"  # CW, half load


class GoalRecorder:
    """A bus that records goal writes (for ramp_to on a simulated clock)."""

    def __init__(self, joint, start_tick):
        self.joint, self.goals, self.tick = joint, [], start_tick

    def read_positions(self, ids):
        return {i: self.tick for i in ids}

    def write_goal_ticks(self, ticks):
        self.goals.append(ticks[self.joint.id])


def test_ramp_peak_speed_on_a_simulated_clock():
    joint = load_robot("quadruped").joint("L1.shoulder")
    bus = GoalRecorder(joint, 512)
    now = [0.0]
    start, duration = ramp_to(bus, joint, 40.0, 50.0, rate_hz=50.0, clock=lambda: now[0],
                              sleep=lambda s: now.__setitem__(0, now[0] + s))
    assert start == 0 and duration == pytest.approx(np.pi / 2 * 40 / 50)  # raised cosine: peak = pi/2 x mean
    angles = joint.to_deg(np.array(bus.goals))
    assert angles[-1] == pytest.approx(40, abs=0.2) and len(angles) == int(np.ceil(duration * 50)) + 1
    assert np.max(np.diff(angles)) * 50 <= 50 + 300 / 1024 * 50  # <= 50 deg/s, give or take one tick of rounding
    with pytest.raises(GaitrunError, match="outside its limits"):
        ramp_to(bus, joint, -61.0, 50.0)


class Stopped(Exception):
    """What the test's stop-signal handler raises (the runner's raises its own)."""


def _stdin_of(kind: str) -> tuple[int, int]:
    """(the fd the test writes answers to, the fd the prompt reads): a terminal or a script's pipe."""
    import os
    import pty

    if kind == "terminal":
        master, slave = pty.openpty()
        return master, slave
    read_end, write_end = os.pipe()
    return write_end, read_end


@pytest.mark.parametrize("kind", ["terminal", "pipe"])
def test_a_stop_signal_given_to_another_thread_still_ends_the_prompt(monkeypatch, kind):
    """The kernel may hand a Ctrl-C or SIGTERM to any thread of the process (numpy's OpenBLAS starts
    one): a prompt still ends with the signal's handler, not at the next line, whether a person types
    at a terminal or a script answers through a pipe (a read blocked in the main thread is not
    interrupted by a signal another thread took; busy-loop suite runs saw a 60 s wait at "Enable torque
    and start?" on a terminal, and `setup` outlive SIGTERM at a piped prompt)."""
    import io
    import os
    import signal
    import sys
    import threading

    from rich.console import Console

    from gaitrun.bench import ask

    writer, reader = _stdin_of(kind)
    monkeypatch.setattr(sys, "stdin", os.fdopen(reader, "r"))
    asked, answered, typed = threading.Event(), threading.Event(), []

    class Screen(io.StringIO):
        def write(self, text):
            asked.set()
            return super().write(text)

    def other_thread():
        asked.wait(10)
        signal.pthread_kill(threading.get_ident(), signal.SIGINT)  # this thread, not the main one
        if not answered.wait(5):  # the old prompt read on until a line came: type one
            typed.append(os.write(writer, b"n\n"))

    def stop(signum, frame):
        raise Stopped

    previous = signal.signal(signal.SIGINT, stop)
    helper = threading.Thread(target=other_thread)
    helper.start()
    try:
        with pytest.raises(Stopped):
            ask(Console(file=Screen()), "Enable torque and start? [y/N]")
        assert not typed  # ended by the signal, with no line typed
    finally:
        answered.set()
        helper.join()
        signal.signal(signal.SIGINT, previous)
        sys.stdin.close()
        os.close(writer)


@pytest.mark.parametrize("kind", ["terminal", "pipe"])
def test_answers_sent_ahead_stay_for_the_next_question(monkeypatch, kind):
    """A script that pipes all its answers at once, or a person who types ahead, gets each line
    used by one question in order, and the end of input is an error, not an empty answer."""
    import io
    import os
    import sys

    from rich.console import Console

    from gaitrun.bench import ask

    writer, reader = _stdin_of(kind)
    monkeypatch.setattr(sys, "stdin", os.fdopen(reader, "r"))
    console = Console(file=io.StringIO())
    try:
        os.write(writer, b"first\n")
        if kind == "pipe":  # a terminal hands over a line per read; a pipe may hold several
            os.write(writer, b"second\nthird\n")
        assert ask(console, "one?") == "first"
        if kind == "terminal":
            os.write(writer, b"second\n")
            os.write(writer, b"third\n")
        assert ask(console, "two?") == "second"
        assert ask(console, "three?") == "third"
        if kind == "pipe":
            os.close(writer)
            writer = None
            with pytest.raises(GaitrunError, match="no answer to 'four\\?': stdin closed"):
                ask(console, "four?")
    finally:
        sys.stdin.close()
        if writer is not None:
            os.close(writer)
