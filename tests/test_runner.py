"""The experiment runner end to end on the virtual bus, through the unmodified SDK.

Runs stream on a simulated clock (``simulated_runs``: no tick is waited for; faults and signals at
times of the run, ``call_at``) unless real time is what a test is about (the wall-clock time stamps)."""

import csv
import io
import json
import math
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from quick_robot import quick_robot
from rich.console import Console

from gaitrun.cli import main
from gaitrun.driver.virtual import Faults, SimServo, VirtualBus
from gaitrun.gaits import make_gait, rule
from gaitrun.gaits.table import write_table
from gaitrun.robots import load_robot
from gaitrun.runner.experiment import Experiment, RunOptions, neutral_pose


def read_log(path: Path):
    meta = json.loads((path / "meta.json").read_text())
    ticks_file = path / "ticks.csv"
    rows = list(csv.DictReader(open(ticks_file))) if ticks_file.exists() else []
    events = [json.loads(line) for line in open(path / "events.jsonl")]
    return meta, rows, events


def run_experiment(tmp_path, robot, gait, vb, **opts):
    options = RunOptions(log_dir=tmp_path, dry_run=True, quiet=True, ramp_in_min_s=0.3, allow_fast=True, **opts)
    return Experiment(robot, gait, options, Console(quiet=True)).run(vb.port)


@pytest.mark.parametrize("name", ["quadruped", "hexapod", "myriapod", "sidewinder"])
def test_dry_run_of_every_shipped_robot(name, tmp_path, capsys, simulated_runs):
    code = main([name, "--dry-run", "--cycles", "1", "--freq", "2", "--allow-fast", "--rate", "50", "--log-dir", str(tmp_path),
                 "--quiet"])
    assert code == 0, capsys.readouterr().err
    (run_dir,) = tmp_path.iterdir()
    assert run_dir.name.endswith(f"-{name}")
    meta, rows, events = read_log(run_dir)
    assert meta["stop_reason"] == "completed" and meta["dry_run"] is True and meta["robot"] == name
    assert meta["robot_sha256"] == load_robot(name).sha256 and meta["ticks"]["count"] + meta["ticks"]["overruns"] == 26  # 0.5 s at 50 Hz
    ticks = meta["ticks"]
    assert ticks["skipped_fraction"] == pytest.approx(ticks["overruns"] / 26)
    assert 0 < ticks["tick_cpu_us_p50"] <= ticks["tick_cpu_us_p99"]  # a tick's work costs CPU time
    assert {r["stage"] for r in rows} == {"ramp_in", "gait", "ramp_out"}
    assert all(r["ok"] == "1" for r in rows)
    kinds = [e["kind"] for e in events]
    assert kinds.index("verified") < kinds.index("torque_on") < kinds.index("torque_off")


def test_ticks_equal_the_gait_table_and_torque_ends_off(tmp_path, simulated_runs):
    robot = load_robot("quadruped")
    gait = make_gait(robot, 0.75, 0.25, rule(robot, 0.75, 0.25), freq_hz=1.0)
    with VirtualBus.from_robot(robot) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=1, rate_hz=100.0, readback_hz=20.0)
        assert all(not s.torque_enabled for s in vb.servos)
        # the last goal each servo received is the neutral pose (0 deg = centre tick here)
        for j in robot.joints:
            assert vb.servo(j.id).goal_position == j.to_ticks(neutral_pose(robot)[robot.joints.index(j)])
    meta, rows, _ = read_log(result.log_path)
    # ticks.csv has the gait table's columns (`gaitrun table`) between t,stage and ok
    table = io.StringIO()
    write_table(gait, table, samples=4)
    header = (result.log_path / "ticks.csv").read_text().splitlines()[0]
    assert header == "t,stage," + table.getvalue().splitlines()[0] + ",ok"
    gait_rows = [r for r in rows if r["stage"] == "gait"]
    assert len(gait_rows) + meta["ticks"]["overruns"] == 101
    t = np.array([float(r["t"]) for r in gait_rows])
    phase = np.array([float(r["phase_c"]) for r in gait_rows])
    # phase comes from the send time: phase_c = 2 pi f t (mod 2 pi)
    np.testing.assert_allclose(np.angle(np.exp(1j * (phase - 2 * math.pi * t))), 0, atol=1e-5)
    angles = np.array([[float(r[n]) for n in gait.joint_names] for r in gait_rows])
    np.testing.assert_allclose(angles, gait.angles(phase), atol=1e-3)
    contacts = np.array([[int(r[f"contact.{leg}"]) for leg in gait.leg_names] for r in gait_rows])
    np.testing.assert_array_equal(contacts, gait.contacts(phase))
    assert meta["gait"]["D"] == 0.75 and meta["gait"]["phase_offset"] == pytest.approx(-0.25 * math.pi)
    assert meta["gait"]["phase_offset_source"] == "rule (sub-unit): phi_0 = (phi - 1/2) pi, phi_bc = (1/2 - phi) pi"
    assert meta["stop_reason"] == "completed" and meta["phase_error_ticks"] is not None  # its size: benchmarks/
    present = list(csv.DictReader(open(result.log_path / "present.csv")))
    assert len(present) >= 2 and set(present[0]) == {"t", *gait.joint_names}


def test_ramps_start_at_present_positions_within_limits_and_speed(tmp_path, simulated_runs):
    robot = load_robot("hexapod")
    gait = make_gait(robot, 0.5, 0.3, freq_hz=2.0)
    rng = np.random.default_rng(3)
    start_deg = {j.id: float(rng.uniform(*j.limits_deg)) for j in robot.joints}
    start_deg[robot.joints[0].id] = robot.joints[0].limits_deg[1] + 2  # moved by hand just past a limit
    servos = [SimServo(j.id, j.servo, position=int(j.to_ticks(start_deg[j.id]))) for j in robot.joints]
    with VirtualBus(servos) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=1, rate_hz=100.0, max_speed_dps=60.0)
    _, rows, _ = read_log(result.log_path)
    ramp = [r for r in rows if r["stage"] == "ramp_in"]
    first = np.array([float(ramp[0][j.name]) for j in robot.joints])
    present = np.array([j.to_deg(j.to_ticks(start_deg[j.id])) for j in robot.joints])
    lo = np.array([j.limits_deg[0] for j in robot.joints])
    hi = np.array([j.limits_deg[1] for j in robot.joints])
    np.testing.assert_allclose(first, np.clip(present, lo, hi), atol=1e-3)
    angles = np.array([[float(r[j.name]) for j in robot.joints] for r in rows])
    assert np.all(angles >= lo - 1e-9) and np.all(angles <= hi + 1e-9)
    ramp_a = np.array([[float(r[j.name]) for j in robot.joints] for r in ramp])
    ramp_t = np.array([float(r["t"]) for r in ramp])
    speed = np.abs(np.diff(ramp_a, axis=0)) / np.diff(ramp_t)[:, None]
    assert speed.max() <= 60.0 * 1.05
    np.testing.assert_allclose(ramp_a[-1], gait.angles(0.0), atol=1e-3)  # it ends on the first pose


def test_start_pose_far_outside_a_limit_is_refused_before_torque(tmp_path):
    robot = load_robot("hexapod")
    gait = make_gait(robot, 0.5, 0.3, freq_hz=0.5)
    j0 = robot.joints[0]
    servos = [SimServo(j.id, j.servo, position=int(j.to_ticks(j.limits_deg[1] + 20 if j is j0 else 0.0)))
              for j in robot.joints]
    with VirtualBus(servos) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=1)
        assert not any(s.torque_enabled for s in vb.servos)
    meta, rows, events = read_log(result.log_path)
    assert result.exit_code == 1 and rows == []
    at = j0.to_deg(j0.to_ticks(j0.limits_deg[1] + 20))  # whole ticks
    assert f"{j0.name} (ID {j0.id}) at {at:+.1f} deg, limits [-30, 30]" in meta["stop_reason"]
    assert "torque_on" not in [e["kind"] for e in events]


@pytest.mark.parametrize("interrupted", [False, True])
def test_ramp_minimums_come_from_the_robot_file_and_no_ramp_beats_the_speed_limit(tmp_path, simulated_runs,
                                                                                 interrupted):
    """gait.ramp_in_min_s / ramp_out_min_s of the robot file shorten the ramps only down to what the
    ramps' speed limit allows: in, out after the cycles, and out after a stop signal (which once
    took a fixed 1 s whatever the distance), each peaks near --max-speed and never above it."""
    robot_file = quick_robot("quadruped", ramp_min_s=0.05)
    max_speed, rate = 15.0, 50.0
    if interrupted:  # ~1 s into the gait (after a ~3.7 s ramp in): a pose far from neutral
        simulated_runs.call_at(simulated_runs.t + 4.7, lambda: os.kill(os.getpid(), signal.SIGINT))
    code = main([robot_file, "--dry-run", "--cycles", "3", "--D", "0.5", "--phi", "0.3", "--freq", "1", "--rate", f"{rate:g}", "--max-speed",
                 f"{max_speed:g}", "--quiet", "--log-dir", str(tmp_path / "runs")])
    assert code == (130 if interrupted else 0)
    (run_dir,) = (tmp_path / "runs").iterdir()
    _, rows, _ = read_log(run_dir)
    names = [j.name for j in load_robot(robot_file).joints]
    for stage in ("ramp_in", "ramp_out"):
        ramp = [r for r in rows if r["stage"] == stage]
        pose = np.array([[float(r[n]) for n in names] for r in ramp])
        speed = np.abs(np.diff(pose, axis=0)).max() * rate  # deg/s between ticks
        assert 0.9 * max_speed < speed <= max_speed * 1.001, (stage, speed)
        assert len(ramp) > 0.05 * rate + 1  # longer than the file's minimum: the speed limit set it


def test_sigint_mid_run_ramps_out_and_leaves_torque_off(tmp_path, simulated_runs):
    robot = load_robot("myriapod")
    gait = make_gait(robot, 0.5, 0.1, freq_hz=0.5)
    clock = simulated_runs
    clock.call_at(clock.t + 1.2, lambda: os.kill(os.getpid(), signal.SIGINT))  # 1.2 s into the ramp in
    with VirtualBus.from_robot(robot) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=10, rate_hz=100.0)
        assert all(not s.torque_enabled for s in vb.servos)
    assert result.exit_code == 130 and result.stop_reason == "interrupted"
    meta, rows, events = read_log(result.log_path)
    assert meta["stop_reason"] == "interrupted"
    assert rows[-1]["stage"] == "ramp_out"
    final = np.array([float(rows[-1][n]) for n in gait.joint_names])
    np.testing.assert_allclose(final, neutral_pose(robot), atol=1e-6)
    ramp_out = [r for r in rows if r["stage"] == "ramp_out"]
    assert 0 < len(ramp_out) <= 101  # to neutral along a 1 s ramp at 100 Hz
    kinds = [e["kind"] for e in events]
    assert "signal" in kinds and kinds.index("signal") < kinds.index("interrupted")
    assert kinds[-2:] == ["torque_off", "stop"]


def test_a_signal_while_the_log_is_finished_still_leaves_a_finished_meta(tmp_path, monkeypatch, simulated_runs):
    # A stop signal between the events' stop line and meta.json (a Ctrl-C storm at the end of a
    # run) once raised from the handler (logging to the closed events file), so meta.json kept
    # "running". The signal is sent from inside the last meta.json write: deterministic.
    from gaitrun.runner.runlog import RunLog

    write_meta = RunLog.write_meta

    def write_meta_with_a_signal(self):
        if self.meta["stop_reason"] != "running":  # close() has begun: the stop line is written
            os.kill(os.getpid(), signal.SIGINT)  # delivered to the runner's handler at once
        write_meta(self)

    monkeypatch.setattr(RunLog, "write_meta", write_meta_with_a_signal)
    robot = load_robot("quadruped")
    gait = make_gait(robot, 0.75, 0.25, rule(robot, 0.75, 0.25), freq_hz=2.0)
    with VirtualBus.from_robot(robot) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=1, rate_hz=50.0)
    meta, _, events = read_log(result.log_path)
    assert result.exit_code == 0 and meta["stop_reason"] == "completed" and "end_time" in meta
    assert events[-1]["kind"] == "stop"


def test_injected_overload_stops_the_run_naming_the_servo(tmp_path, simulated_runs):
    robot = load_robot("hexapod")
    gait = make_gait(robot, 0.5, 0.3, freq_hz=1.0)
    with VirtualBus.from_robot(robot, faults=Faults(hardware_error=(4, "overload", "torque-on+80"))) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=5, rate_hz=100.0, health_hz=5.0)
        assert all(not s.torque_enabled for s in vb.servos)
    assert result.exit_code == 1
    assert result.stop_reason.startswith("error: P2.shoulder (ID 4)") and "overload" in result.stop_reason
    meta, rows, events = read_log(result.log_path)
    assert meta["stop_reason"] == result.stop_reason
    assert any(e["kind"] == "fault" and e["servo"] == 4 for e in events)
    # torque off at once: no ramp out, and the run ended long before its 5 cycles (501 gait ticks)
    assert not [r for r in rows if r["stage"] == "ramp_out"]
    gait_rows = [r for r in rows if r["stage"] == "gait"]
    assert 0 < len(gait_rows) < 250
    assert len(gait_rows) == meta["ticks"]["count"]  # the rows queued by the gait ticks were written


def test_unplugged_adapter_ends_with_a_complete_log(tmp_path, simulated_runs):
    robot = load_robot("hexapod")
    gait = make_gait(robot, 0.5, 0.3, freq_hz=1.0)
    with VirtualBus.from_robot(robot, faults=Faults(unplug_after="torque-on+80")) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=5, rate_hz=100.0)
    assert result.exit_code == 1 and "unplugged" in result.stop_reason
    meta, rows, events = read_log(result.log_path)
    assert meta["stop_reason"] == result.stop_reason and "end_time" in meta
    assert rows and all(set(r) == set(rows[0]) for r in rows)  # every row complete
    assert events[-1]["kind"] == "stop"


def test_missing_ids_are_refused_before_any_torque(tmp_path, capsys, short_reply_timeout):
    robot = load_robot("myriapod")
    gait = make_gait(robot, 0.5, 0.1)
    with VirtualBus.from_robot(robot, faults=Faults(silent_ids={3, 17, 22})) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=1)
        assert all(s.read("torque_enable") == 0 for s in vb.servos)
        assert all(len(s.goal_log) == 0 for s in vb.servos)  # nothing was ever commanded
    assert result.exit_code == 1
    assert "P2.lift (ID 3), body1 (ID 17), body6 (ID 22)" in result.stop_reason
    meta, rows, events = read_log(result.log_path)
    assert "torque_on" not in [e["kind"] for e in events] and rows == []
    # and through the CLI: one line, exit 1
    code = main(["myriapod", "--dry-run", "--silent", "3,17", "--log-dir", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and "missing servos P2.lift (ID 3), body1 (ID 17)" in err and "Traceback" not in err


def test_bad_run_arguments(tmp_path, capsys):
    assert main(["hexapod", "--dry-run", "--cycles", "0"]) == 2  # bad arguments: exit 2
    assert "--cycles must be at least 1" in capsys.readouterr().err
    assert main(["hexapod", "--dry-run", "--rate", "0.5"]) == 2
    assert "--rate must be at least 1 Hz, got 0.5" in capsys.readouterr().err
    assert main(["hexapod", "--silent", "3"]) == 2
    assert "add --dry-run" in capsys.readouterr().err


def test_second_sigint_disables_torque_at_once(tmp_path, simulated_runs):
    robot = load_robot("myriapod")
    gait = make_gait(robot, 0.5, 0.1, freq_hz=0.5)
    clock = simulated_runs
    for after in (1.0, 1.15):  # the second one 15 ticks into the ramp out the first one began
        clock.call_at(clock.t + after, lambda: os.kill(os.getpid(), signal.SIGINT))
    with VirtualBus.from_robot(robot) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=10, rate_hz=100.0)
        assert all(not s.torque_enabled for s in vb.servos)
    assert result.exit_code == 130
    meta, rows, events = read_log(result.log_path)
    kinds = [e["kind"] for e in events]
    assert meta["stop_reason"] == "interrupted" and "hard_stop" in kinds
    ramp_out = [r for r in rows if r["stage"] == "ramp_out"]
    assert len(ramp_out) < 50  # the 1 s ramp (100 ticks) was cut short
    assert len([r for r in rows if r["stage"] == "gait"]) == meta["ticks"]["count"]  # every gait tick's row
    stages = [r["stage"] for r in rows]
    assert stages == sorted(stages, key=["ramp_in", "gait", "ramp_out"].index)  # in the order sent


def test_real_hardware_asks_before_torque_and_refusal_moves_nothing(tmp_path, simulated_runs):
    robot = load_robot("quadruped")
    gait = make_gait(robot, 0.75, 0.25, freq_hz=2.0)
    asked = []
    with VirtualBus.from_robot(robot) as vb:
        options = RunOptions(log_dir=tmp_path, dry_run=False, quiet=True, cycles=1, ramp_in_min_s=0.2, allow_fast=True)
        refuse = Experiment(robot, gait, options, Console(quiet=True), confirm=lambda s: asked.append(s) or False)
        result = refuse.run(vb.port)
        assert result.exit_code == 1 and "not confirmed" in result.stop_reason
        assert all(len(s.goal_log) == 0 and not s.torque_enabled for s in vb.servos)
        # the question lists every joint that will move, with its ID and model
        assert all(f"{j.name:<12} id {j.id:>3} {j.model}" in asked[0] for j in robot.joints)
        accept = Experiment(robot, gait, options, Console(quiet=True), confirm=lambda s: True)
        assert accept.run(vb.port).exit_code == 0
        # --yes skips the question (a confirm that fails the test if called)
        yes = RunOptions(log_dir=tmp_path, dry_run=False, yes=True, quiet=True, cycles=1, ramp_in_min_s=0.2,
                         allow_fast=True)
        assert Experiment(robot, gait, yes, Console(quiet=True), confirm=pytest.fail).run(vb.port).exit_code == 0


def test_port_defaults_to_the_one_adapter(monkeypatch, capsys, tmp_path):
    from gaitrun.driver import ports as driver_ports
    from gaitrun.driver.ports import PortInfo

    def fake(found):
        return lambda all_ports=False, **kw: list(found)

    monkeypatch.chdir(tmp_path)  # the default log folder, runs/, is made here
    monkeypatch.setattr(driver_ports, "list_ports", fake([]))
    assert main(["hexapod", "--yes"]) == 1
    assert "no U2D2/USB2Dynamixel adapter found; pass --port PATH" in capsys.readouterr().err
    two = [PortInfo("/dev/ttyUSB0", "U2D2", 0x0403, 0x6014, "", None, 1),
           PortInfo("/dev/ttyUSB1", "USB2Dynamixel", 0x0403, 0x6001, "", None, 1)]
    monkeypatch.setattr(driver_ports, "list_ports", fake(two))
    assert main(["hexapod", "--yes"]) == 1
    assert "several adapters found (/dev/ttyUSB0, /dev/ttyUSB1); choose one with --port" in capsys.readouterr().err


def test_gm_body_mode_is_recorded_in_the_run_log(tmp_path, simulated_runs):
    from gaitrun.gaits.mechanics.gm_coordination import gm_coordination

    code = main(["hexapod", "--D", "0.5", "--phi", "0.3", "--body", "gm", "--dry-run", "--cycles", "1", "--freq", "2", "--allow-fast",
                 "--log-dir", str(tmp_path), "--quiet"])
    assert code == 0
    (run_dir,) = tmp_path.iterdir()
    meta, rows, _ = read_log(run_dir)
    phi0 = gm_coordination(load_robot("hexapod"), 0.5, 0.3).phase_offset
    assert meta["gait"]["body"] == "gm" and meta["gait"]["phase_offset"] == pytest.approx(phi0)
    assert "maximises predicted travel" in meta["gait"]["phase_offset_source"]
    gait_rows = [r for r in rows if r["stage"] == "gait"]
    for r in gait_rows[:20]:
        wrapped = (float(r["phase_b"]) - float(r["phase_c"]) - phi0 + math.pi) % (2 * math.pi) - math.pi
        assert abs(wrapped) < 1e-5


def test_failed_reads_are_counted_and_the_gait_goes_on(tmp_path, simulated_runs):
    robot = load_robot("hexapod")
    gait = make_gait(robot, 0.5, 0.3, freq_hz=1.0)
    clock = simulated_runs
    with VirtualBus.from_robot(robot) as vb:
        # servo 5 stops answering half a second into the run, for less than the 2 s that make it lost
        clock.call_at(clock.t + 0.5, lambda: setattr(vb, "faults", Faults(silent_ids={5})))
        clock.call_at(clock.t + 1.6, lambda: setattr(vb, "faults", Faults()))
        result = run_experiment(tmp_path, robot, gait, vb, cycles=2, rate_hz=100.0, readback_hz=10.0,
                                health_hz=4.0)
        assert all(not s.torque_enabled for s in vb.servos)  # broadcast/sync torque off reaches it too
    assert result.exit_code == 0 and result.stop_reason == "completed"
    meta, rows, events = read_log(result.log_path)
    failed = [e for e in events if e["kind"] in ("read_failed", "health_failed")]
    assert meta["read_errors"] == len(failed) > 0 and all("P3.lift (ID 5)" in e["message"] for e in failed)
    gait_rows = [r for r in rows if r["stage"] == "gait"]
    assert len(gait_rows) + meta["ticks"]["overruns"] == 201  # the open-loop gait went on to the end
    present = list(csv.DictReader(open(result.log_path / "present.csv")))
    assert any(r["P3.lift"] == "nan" for r in present)  # servo 5 is P3.lift


def test_a_health_read_that_does_not_fit_waits_and_never_runs_blocking(tmp_path):
    from gaitrun.driver.bus import Health
    from gaitrun.runner.display import RunState
    from gaitrun.runner.runlog import RunLog
    from gaitrun.runner.slack_poller import SlackPoller

    robot = load_robot("hexapod")
    now = [100.0]
    polled = []

    class SlowBus:  # every read takes 20 ms, more than the slack of a 100 Hz tick
        def read_health(self, ids):
            polled.append(now[0])
            now[0] += 0.02
            return [Health(i, "XL-320", 2.0, 7.4, 30, ()) for i in ids]

    log = RunLog(tmp_path, robot.name, {})
    poller = SlackPoller(SlowBus(), robot, log, RunState(), readback_hz=0.0, health_hz=1.0, clock=lambda: now[0],
                         health_cost_s=0.02)
    poller.start()  # health due now (100 s)
    for _ in range(600):  # 6 s of ticks with 8 ms of slack each
        poller(0.008)
        now[0] += 0.01
    # deferred while it does not fit; once it was polled anyway when 2 s overdue, stalling a tick
    # by 20 ms (issue 26): preflight.health_shortfall now says up front that no health read fits
    assert poller.reads_deferred == 600 and polled == []
    events = [json.loads(line) for line in open(log.path / "events.jsonl")]
    assert [e["kind"] for e in events].count("reads_deferred") == 1
    assert "a read takes 20.0 ms but only 8.0 ms are free" in events[0]["message"]


def test_one_slow_read_does_not_defer_every_later_readback(tmp_path):
    # Under load one read can take 60 ms; reads fit only while 1.5 x the typical cost fits the
    # slack, so a typical cost taken as a moving average of that read (13.6 ms) deferred every
    # later readback of the run (a 100 Hz run with 8 ms of slack made none): the median ignores it.
    from gaitrun.runner.display import RunState
    from gaitrun.runner.runlog import RunLog
    from gaitrun.runner.slack_poller import SlackPoller

    robot = load_robot("hexapod")
    now, costs = [100.0], iter([0.060])

    class Bus:
        def read_positions(self, ids):
            now[0] += next(costs, 0.001)  # the first read is slow, the rest take 1 ms
            return {i: 512 for i in ids}

    log = RunLog(tmp_path, robot.name, {})
    poller = SlackPoller(Bus(), robot, log, RunState(), readback_hz=20.0, health_hz=0.0, clock=lambda: now[0])
    poller.start()
    for _ in range(200):  # 2 s of 100 Hz ticks with 8 ms of slack each
        poller(0.008)
        now[0] += 0.01
    assert poller.read_cost == pytest.approx(0.001, abs=1e-9)  # the last five reads took 1 ms; the 60 ms one is gone
    assert poller.readback_reads >= 38 and poller.reads_deferred == 0  # 20 Hz for 2 s (less the slow read's time)


def test_reads_deferred_by_a_passing_load_come_back(tmp_path):
    """Three slow health reads in a row (a busy machine for a moment) teach a cost that no slot
    fits; with no read made, nothing could unlearn it, and the run read no health to its end (the
    display said "max –" to the last frame): while the reads wait, the learnt costs give way to
    the wire budget's, one per RELEARN_S, and health is read again once the load has passed."""
    from gaitrun.driver.bus import Health
    from gaitrun.runner.display import RunState
    from gaitrun.runner.runlog import RunLog
    from gaitrun.runner.slack_poller import RELEARN_S, SlackPoller

    robot = load_robot("hexapod")
    now, costs, polled = [100.0], iter([0.030] * 3), []

    class Bus:
        def read_health(self, ids):
            polled.append(now[0])
            now[0] += next(costs, 0.001)  # three slow reads, then 1 ms each
            return [Health(i, "XL-320", 2.0, 7.4, 30 + i, ()) for i in ids]

    log = RunLog(tmp_path, robot.name, {})
    state = RunState()
    poller = SlackPoller(Bus(), robot, log, state, readback_hz=0.0, health_hz=1.0, clock=lambda: now[0],
                         health_cost_s=0.001)
    poller.start()
    for _ in range(1000):  # 10 s of 100 Hz ticks with 8 ms of slack each
        poller(0.008)
        now[0] += 0.01
    slow, later = polled[:3], polled[3:]
    # the third slow read (30 ms), the next tick's wait (10 ms), then three learnt costs forgotten
    assert later[0] - slow[-1] == pytest.approx(0.03 + 0.01 + 3 * RELEARN_S, abs=0.011)
    assert poller.health_rounds >= 6 and len(later) >= 6 * len(robot.joints)  # then every round again
    assert state.hottest == f"{30 + robot.joints[-1].id} °C {robot.joints[-1].name} (ID {robot.joints[-1].id})"


def test_a_health_round_whose_last_servo_fails_still_shows_the_others(tmp_path):
    """A round's pieces are one servo per slot: when the last servo's read failed, the round ended
    unshown and unlogged (a busy machine's timeouts left the display at "max –"); now the servos
    read are shown and logged, and only a round of every servo counts in ``health_rounds``."""
    from gaitrun.driver.bus import Health
    from gaitrun.driver.bus_errors import ServoTimeout
    from gaitrun.runner.display import RunState
    from gaitrun.runner.runlog import RunLog
    from gaitrun.runner.slack_poller import SlackPoller

    robot = load_robot("hexapod")
    last = robot.joints[-1].id

    class Bus:
        def read_health(self, ids):
            (i,) = ids
            if i == last:
                raise ServoTimeout(i, "health", "no status packet")
            return [Health(i, "XL-320", 2.0, 7.0 + i / 100, 30 + i, ())]

    log = RunLog(tmp_path, robot.name, {})
    state = RunState()
    poller = SlackPoller(Bus(), robot, log, state, readback_hz=0.0, health_hz=1.0, clock=lambda: 100.0)
    poller.start()
    for _ in range(len(robot.joints)):
        poller(0.008)
    hottest = max((j for j in robot.joints if j.id != last), key=lambda j: j.id)
    coolest = min(robot.joints, key=lambda j: j.id)
    assert state.hottest == f"{30 + hottest.id} °C {hottest.name} (ID {hottest.id})"
    assert state.lowest_voltage == f"{7.0 + coolest.id / 100:.1f} V {coolest.name} (ID {coolest.id})"
    assert poller.health_rounds == 0 and poller.read_errors == 1
    events = [json.loads(line) for line in open(log.path / "events.jsonl")]
    assert [e["kind"] for e in events] == ["health_failed", "health"]
    assert events[1]["servos"] == len(robot.joints) - 1


def test_meta_has_the_utc_time_of_the_first_gait_tick(tmp_path):
    from datetime import datetime, timedelta

    robot = load_robot("quadruped")
    gait = make_gait(robot, 0.75, 0.25, freq_hz=2.0)
    with VirtualBus.from_robot(robot) as vb:
        result = run_experiment(tmp_path, robot, gait, vb, cycles=1, rate_hz=50.0)
    meta, rows, events = read_log(result.log_path)
    t0 = datetime.fromisoformat(meta["t0_utc"])
    assert t0.utcoffset() == timedelta(0)
    start, end = datetime.fromisoformat(meta["start_time"]), datetime.fromisoformat(meta["end_time"])
    gait_stage = next(datetime.fromisoformat(e["time"]) for e in events if e["kind"] == "stage" and e["message"] == "gait")
    assert start + timedelta(seconds=0.3) <= t0 <= end  # after the ramp in (at least 0.3 s here)
    assert abs((t0 - gait_stage).total_seconds()) < 0.1  # the stage event is logged just before t = 0


def test_ticks_time_is_one_clock_across_stages(tmp_path, simulated_runs):
    """t never goes back: every stage's rows are timed from the gait's start, and the gait starts
    one period after the ramp in's last tick (a ramp in of 0.305 s lasts 31 whole ticks at 100 Hz:
    with a time base per stage its last row said t = +0.005 s, after the gait's first row at 0)."""
    robot = load_robot("hexapod")
    gait = make_gait(robot, 0.5, 0.3, freq_hz=2.0)
    with VirtualBus.from_robot(robot) as vb:
        options = RunOptions(log_dir=tmp_path, dry_run=True, quiet=True, ramp_in_min_s=0.305, allow_fast=True,
                             cycles=1, rate_hz=100.0)
        result = Experiment(robot, gait, options, Console(quiet=True)).run(vb.port)
    meta, rows, _ = read_log(result.log_path)
    assert meta["stop_reason"] == "completed"
    t = np.array([float(r["t"]) for r in rows])
    stage = [r["stage"] for r in rows]
    assert np.all(np.diff(t) > 0)
    first_gait = stage.index("gait")
    last_ramp_in = t[first_gait - 1]
    assert stage[first_gait - 1] == "ramp_in" and last_ramp_in < 0 <= t[first_gait]
    # the ramp's ticks and the gait's lie on one grid of 10 ms deadlines ending at t = -10 ms
    ramp_t = t[:first_gait]
    assert len(ramp_t) + meta["ticks"]["overruns"] >= 32
    np.testing.assert_allclose(ramp_t[-1], -0.010, atol=0.005)
    assert stage[-1] == "ramp_out" and t[stage.index("ramp_out")] > t[first_gait + 1]


def test_the_highest_rate_is_the_wires(tmp_path, capsys, simulated_runs):
    """--rate goes up to what the robot's sync write leaves on a 1 Mbps wire: the myriapod's 83-byte
    write takes 0.83 ms, so 1200 Hz streams and 1300 Hz is refused naming 1204 Hz (docs/hardware.md)."""
    args = ["myriapod", "--dry-run", "--cycles", "1", "--freq", "2", "--allow-fast", "--quiet", "--log-dir", str(tmp_path)]
    assert main([*args, "--rate", "1300"]) == 2  # a refusal (preflight.RunRefused)
    assert "the largest rate that fits is 1204 Hz" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # refused before a run log
    assert main([*args, "--rate", "1200"]) == 0, capsys.readouterr().err
    (run_dir,) = tmp_path.iterdir()
    meta, rows, _ = read_log(run_dir)
    assert meta["rate_hz"] == 1200 and meta["ticks"]["count"] + meta["ticks"]["overruns"] == 601
    assert len([r for r in rows if r["stage"] == "gait"]) == meta["ticks"]["count"]


def test_queued_gait_rows_are_the_rows_of_the_pose_sent(tmp_path):
    """Rows written later from the queue are, byte for byte, the rows record() writes for
    CycleTable.setpoint's pose at the same phase (the previous per-tick path); a deadline writes
    only part of the queue, in order, and the rest comes next time."""
    from gaitrun.runner.runlog import RunLog
    from gaitrun.runner.tick_recorder import TickRecorder

    gait = make_gait(load_robot("myriapod"), 0.5, 0.1)
    table = gait.cycle_table()
    phases = np.random.default_rng(4).uniform(0, 2 * math.pi, 100).tolist()
    phases[:3] = [0.0, 1e-7, -gait._leg_offset[1] % (2 * math.pi)]  # a contact transition too
    logs = []
    for name in ("queued", "at once"):
        log = RunLog(tmp_path / name, "myriapod", {})
        rec = TickRecorder(log, gait, 100.0, table)
        for k, p in enumerate(phases):
            if name == "queued":
                rec.pending.append((0.01 * k - 0.3, p, k % 7 != 0))
                if k == 40:
                    late = iter([1.0] * 10)  # the deadline has passed: one chunk all the same
                    rec.write_pending(until=0.5, clock=lambda late=late: next(late))
                    assert len(rec.pending) == 41 - 16
                    early = iter([0.0, 1.0])  # still before the deadline after the first chunk
                    rec.write_pending(until=0.5, clock=lambda early=early: next(early))
                    assert len(rec.pending) == 0  # 16 + 9: the rest fitted
            else:
                angles, _, contacts = table.setpoint(p)
                rec.record(0.01 * k - 0.3, "gait", p, angles, contacts, k % 7 != 0)
        rec.write_pending()
        log.close("completed")
        (run,) = (tmp_path / name).iterdir()
        logs.append((run / "ticks.csv").read_text())
    assert logs[0] == logs[1] and len(logs[0].splitlines()) == 101
