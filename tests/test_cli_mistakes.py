"""Mistakes at the command line (issue 25), in-process through ``gaitrun.cli.main``: argument errors
exit 2 as the README says, a forgotten robot is named, a port mistake leaves no run folder, servos
the robot file does not use are named, campaign files are read as their writer meant, a stopped
``servo scan`` keeps what it found (a subprocess: the signal is what is tested)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest
from test_bad_input import TINY as BAD_INPUT_TINY

from gaitrun.cli import main
from gaitrun.driver.bus import Bus
from gaitrun.driver.virtual import VirtualBus
from gaitrun.robots import load_robot
from gaitrun.tracking.campaign_plan import CampaignError, load_plan, read_index

TINY = BAD_INPUT_TINY.replace("freq_hz: 1}", "freq_hz: 0.01}")  # the same small robot, walking slowly


def exit_code(argv: list[str]) -> int:
    """main's return value, or the code argparse exits with."""
    try:
        return main(argv)
    except SystemExit as stop:
        return int(stop.code)


@pytest.mark.parametrize("argv, fragment", [
    (["predict", "hexapod", "--D", "1.5"], "duty factor D must be within (0, 1), got 1.5"),
    (["hexapod", "--D", "1.5", "--dry-run"], "duty factor D must be within (0, 1), got 1.5"),
    (["show", "hexapod", "--phi", "1.2"], "lateral phase lag phi must be within [0, 1), got 1.2"),
    (["hexapd", "--dry-run"], "unknown robot 'hexapd' (did you mean 'hexapod'?)"),
    (["predict", "nosuchrobot"], "unknown robot 'nosuchrobot'"),
    (["show", "hexapod", "--body", "rule", "--phase-offset", "1"], "cannot be combined"),
    (["hexapod", "--dry-run", "--cycles", "0"], "--cycles must be at least 1"),
])
def test_bad_arguments_exit_2_as_documented(argv, fragment, capsys):
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("argv, fragment", [
    (["map", "hexapod", "--grid", "2", "--scheduler", "tcp://127.0.0.1:8786"],
     '--scheduler needs Dask\'s distributed, which is not installed: pip install "gaitrun[cluster]"'),
])
def test_an_option_whose_extra_is_missing_exits_2_naming_the_install(argv, fragment, capsys, monkeypatch, tmp_path):
    """Without the cluster extra (``distributed`` made unimportable here), --scheduler is refused
    in one line that names the pip install, before any cell is computed."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.chdir(tmp_path)
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # no CSV, no PNG


def test_a_forgotten_robot_is_named_not_an_invalid_choice(capsys):
    assert exit_code(["--D", "0.5", "--phi", "0.3", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice" not in err and "which robot? the robot comes first" in err
    assert "gaitrun hexapod --D 0.5 --phi 0.3 --dry-run" in err and "quadruped" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("port, fragment", [("/dev/null", "it is not a serial adapter"),
                                            ("/dev/gaitrun-none", "no such port")])
def test_a_port_mistake_leaves_no_run_folder(tmp_path, capsys, port, fragment):
    runs = tmp_path / "runs"
    assert main(["hexapod", "--port", port, "--yes", "--quiet", "-o", str(runs)]) == 1
    err = capsys.readouterr().err
    assert fragment in err and "no run log: the port never opened" in err
    assert not runs.exists() or not any(runs.iterdir())


def test_a_busy_port_leaves_no_run_folder_and_a_failure_after_opening_keeps_its_log(tmp_path, capsys):
    robot = load_robot("quadruped")
    with VirtualBus.from_robot(robot, faults=None) as vb:
        with Bus(vb.port, robot):  # holds the port's lock, as another runner would
            assert main(["quadruped", "--port", vb.port, "--yes", "--quiet", "-o", str(tmp_path / "busy")]) == 1
        assert "is in use by this process" in capsys.readouterr().err
        assert not any((tmp_path / "busy").iterdir())
    # the port opens, a servo is missing: the run folder holds how it ended
    assert main(["quadruped", "--dry-run", "--quiet", "--silent", "3", "-o", str(tmp_path / "opened")]) == 1
    (run,) = (tmp_path / "opened").iterdir()
    meta = json.loads((run / "meta.json").read_text())
    assert "missing servos R1.lift (ID 3)" in meta["stop_reason"] and (run / "robot.yaml").is_file()
    kinds = [json.loads(line)["kind"] for line in (run / "events.jsonl").read_text().splitlines()]
    assert kinds[0] == "stage" and kinds[-1] == "stop"  # the events before the folder existed are in it


def test_a_run_names_the_servos_its_file_does_not_use(tmp_path, capsys, simulated_runs):
    tiny = tmp_path / "tiny.yaml"
    tiny.write_text(TINY)
    bigger = load_robot("quadruped")  # XL-320 IDs 1-8 and an AX-12A body joint, ID 10
    with VirtualBus.from_robot(bigger) as vb:
        assert main([str(tiny), "--port", vb.port, "--yes", "--quiet", "--cycles", "1", "--rate", "50", "--freq", "1",
                     "--allow-fast", "-o", str(tmp_path / "runs")]) == 0
        moved = {s.id for s in vb.servos if s.goal_log}
    err = capsys.readouterr().err
    others = sorted({j.id for j in bigger.joints} - {1, 2, 3, 4})
    assert others == [5, 6, 7, 8, 10]
    line = next(x for x in err.splitlines() if "servos on the bus that tiny does not use" in x)
    for servo_id in others:
        assert f"ID {servo_id} (" in line
    assert "ID 10 (AX-12A, Protocol 1.0)" in line and "`gaitrun servo scan`" in line
    assert moved <= {1, 2, 3, 4}  # they were left alone
    (run,) = (tmp_path / "runs").iterdir()
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    assert [e["servos"] for e in events if e["kind"] == "other_servos"] == [others]


# ---------------------------------------------------------------- campaigns


def test_campaign_analyze_given_the_campaign_file_says_which_folder(tmp_path, capsys):
    plan = tmp_path / "sweep.yaml"
    plan.write_text("robot: hexapod\ngaits: [{phi: 0.3}]\n")
    assert main(["campaign", "analyze", str(plan), "--takes", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "Not a directory" not in err and "sweep.yaml: is a file; expected the campaign folder" in err
    assert "campaigns/sweep" in err


@pytest.mark.parametrize("text, message", [
    ("robot: hexapod\ngaits: [{phi: 0.3, trials: 3, takes: [Take 1, Take 2]}]\n",
     "takes names 2 take(s) for 3 trials: name one take per trial"),
    ("robot: hexapod\ngaits: [{phi: 0.3, bdy: gm}]\n", "unknown key 'bdy' (did you mean 'body'?)"),
    ("robot: hexapod\ngird: {phi: [0.3]}\n", "unknown key 'gird' (did you mean 'grid'?)"),
    ("robot: hexapod\ndefaults: {cylces: 2}\ngaits: [{phi: 0.3}]\n", "unknown key 'cylces' (did you mean 'cycles'?)"),
])
def test_campaign_file_mistakes(tmp_path, capsys, text, message):
    plan = tmp_path / "c.yaml"
    plan.write_text(text)
    with pytest.raises(CampaignError) as info:
        load_plan(plan)
    assert message in str(info.value)
    assert main(["campaign", "run", str(plan), "--dry-run", "-o", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err


def test_campaign_robot_is_relative_to_the_file_and_a_repeated_warning_is_said_once(tmp_path, capsys,
                                                                                   monkeypatch, simulated_runs):
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "tiny.yaml").write_text(TINY)
    (lab / "sweep.yaml").write_text("robot: tiny.yaml\ndefaults: {freq: 1, cycles: 1, rate: 50, trials: 2}\n"
                                    "gaits: [{D: 0.5, phi: 0.5, body: none}]\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # not the campaign file's folder
    assert load_plan(lab / "sweep.yaml").robot == str(lab / "tiny.yaml")
    folder = tmp_path / "c"
    assert main(["campaign", "run", str(lab / "sweep.yaml"), "--dry-run", "--yes", "--quiet", "--allow-fast",
                 "-o", str(folder)]) == 0
    said = capsys.readouterr()
    rows = read_index(folder)
    assert [r["status"] for r in rows] == ["completed", "completed"]
    assert all(json.loads((folder / r["run"] / "meta.json").read_text())["robot"] == "tiny" for r in rows)
    text = said.out + said.err
    assert text.count("statically unstable") == 1  # the same gait's warning, two trials
    for r in rows:  # each run log still records it
        kinds = [json.loads(x)["kind"] for x in (folder / r["run"] / "events.jsonl").read_text().splitlines()]
        assert "warning" in kinds


# ---------------------------------------------------------------- output


def test_show_and_predict_titles_are_whole_lines_at_80_columns(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["show", "myriapod", "--D", "0.5", "--phi", "0.3"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "myriapod: D = 0.5, phi_lat = 0.3, body = rule, phi_0 = -0.628 rad (-0.200 pi)" in out
    assert main(["predict", "sidewinder", "--D", "0.5", "--phi", "0.3", "--body", "none"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "sidewinder: D = 0.5, phi_lat = 0.3, body = none (model prediction)" in out


def test_a_stopped_servo_scan_prints_what_it_found_and_exits_130():
    """SIGINT once the first step (1 Mbps, Protocol 2.0) is reported: its servos are printed (JSON)."""
    proc = subprocess.Popen([sys.executable, "-m", "gaitrun", "servo", "scan", "--dry-run", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        first = proc.stderr.readline()  # piped: one line per step
        assert first.startswith("scanned 1000000 bps Protocol 2.0"), first
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err
    found = json.loads(out)
    xl320 = sorted(j.id for j in load_robot("quadruped").joints if j.model == "XL-320")  # the dry run's servos
    assert sorted(f["id"] for f in found if f["baud"] == 1_000_000 and f["protocol"] == 2) == xl320
    assert "the scan was stopped after" in err and err.strip().endswith("interrupted: stopped by Ctrl-C")
