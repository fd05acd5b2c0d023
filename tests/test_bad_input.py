"""Every bad input, through the real command line: ``gaitrun.cli.main`` in this process for every
case, and for the cases of :data:`IN_A_PROCESS` also a ``python -m gaitrun`` process, whose own
stderr and exit status must say the same.

Each case is (arguments, expected exit code, a fragment of the message). The message must be
on one line of stderr, the exit code non-zero, and no traceback anywhere (in this process: no
exception leaves ``main``). ``{tmp}`` in an argument is a scratch folder holding the files of
:data:`FILES`. Add a case as one row.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from importlib.util import find_spec
from pathlib import Path

import pytest

from gaitrun.cli import main

TINY = ("name: tiny\njoints:\n"
        "  - {name: L1.lift, id: 1, model: XL-320, limits_deg: [-30, 30]}\n"
        "  - {name: L1.shoulder, id: 2, model: XL-320, limits_deg: [-45, 45]}\n"
        "  - {name: R1.lift, id: 3, model: XL-320, direction: -1, limits_deg: [-30, 30]}\n"
        "  - {name: R1.shoulder, id: 4, model: XL-320, direction: -1, limits_deg: [-45, 45]}\n"
        "geometry: {body_length_m: 0.2, mass_kg: 0.2, segment_length_m: 0.1, hip_half_width_m: 0.03, "
        "leg_length_m: 0.05}\n"
        "ground: {model: isotropic_coulomb, params: {mu: 0.4}}\n"
        "gait: {amp_shoulder_deg: 20, amp_body_deg: 0, lift_stance_deg: 0, lift_swing_deg: 20, freq_hz: 1}\n")

# name -> content of the scratch files the cases refer to as {tmp}/name
FILES = {
    "a.txt": "not a folder\n",
    "robots/tiny.yaml": TINY,
    "robots/typo.yaml": TINY.replace("id: 4,", "id: 4, zero_ofset_deg: 2,"),
    "robots/dup.yaml": TINY + "ground: {model: dry}\n",
    "robots/tab.yaml": TINY.replace("joints:\n  - {name: L1.lift", "joints:\n\t- {name: L1.lift"),
    "robots/enum.yaml": TINY.replace("model: isotropic_coulomb", "model: isotropic_colomb"),
    "robots/limits.yaml": TINY.replace("limits_deg: [-45, 45]}", "limits_deg: 45}", 1),
    "robots/ramp.yaml": TINY.replace("freq_hz: 1}", "freq_hz: 1, ramp_in_min_s: 0}"),
    "no_t.csv": "time,L1.shoulder\n0,1\n",
    "oops.csv": "t,L1.shoulder\n0,1\n0.1,oops\n",
    "run/meta.json": '{"cycles": 2, "gait": {"freq_hz": 0.5, "D": 0.5, "phi": 0.3}}\n',
    "truncated.csv": "Format Version,1.23,Export Frame Rate,120\n\n,Type,Marker\n,Name,m\n,ID,1\n,,Position\n"
                     "Frame,Time (Seconds),X\n0,0.0,1.5\n1,0.008333\n",
    "backwards.csv": "Format Version,1.23,Export Frame Rate,120\r\n\r\n,Type,Marker\r\n,Name,m\r\n,ID,1\r\n"
                     ",,Position\r\nFrame,Time (Seconds),X\r\n0,0.0,1.5\r\n1,0.008333,1.6\r\n0,0.0,1.7\r\n",
    "binary.csv": "\x00\x01\x02 not text",
    "animal.csv": "t,leg,tail\n0,1,2\n0.1,2,3\n",
    "bad_campaign.yaml": "robot: hexapod\ngrid: {phi: [0.3, 1.2]}\n",
    "mocap_campaign.yaml": "robot: hexapod\nmocap: 5\ngaits: [{phi: 0.3}]\n",
    "virtual_campaign.yaml": "robot: hexapod\nmocap: virtual\ngaits: [{phi: 0.3}]\n",
    "ids/spaced.yaml": TINY.replace("name: tiny\n", "name: tiny\nrobot_id: lab 2\n"),
}

SWEEPS = ("map hexapod --grid 2", "campaign fit-model {tmp}/nocampaign", "campaign suggest {tmp}/nocampaign")
NO_SCHEDULER = ("--scheduler nonsense://x: no Dask scheduler answers there" if find_spec("distributed") else
                "--scheduler needs Dask's distributed, which is not installed")

CASES: list[tuple[str, int, str]] = [
    # -- commands, flags, choices: "did you mean"
    ("scna", 2, "unknown command 'scna' (did you mean 'scan'?)"),
    ("show hexapod --bdy rule", 2, "unrecognized arguments: --bdy rule (did you mean '--body'?)"),
    ("show hexapod --body rul", 2, "invalid choice: 'rul'"),
    ("show hexapod --body rul", 2, "(did you mean 'rule'?)"),
    ("show hexapod --phi x", 2, "expected a number or a fraction like 2/3, got 'x'"),
    # -- robots by name
    ("hexapd --dry-run",2, "unknown robot 'hexapd' (did you mean 'hexapod'?)"),
    ("predict nosuchrobot",2, "unknown robot 'nosuchrobot'"),
    ("check {tmp}/nothere.yaml", 1, "nothere.yaml: 1 problem"),
    # -- robot files: every problem on its line, with a suggestion
    ("check {tmp}/robots/typo.yaml", 1, "line 6: joint R1.shoulder: zero_ofset_deg: unknown key (did you mean "
                                        "'zero_offset_deg'?)"),
    ("check {tmp}/robots/dup.yaml", 1, "line 10: ground: duplicate key (first on line 8)"),
    ("check {tmp}/robots/tab.yaml", 1, "line 3: a tab in the indentation: use spaces"),
    ("check {tmp}/robots/enum.yaml", 1, "line 8: ground.model: unknown ground model 'isotropic_colomb' (did you"),
    ("check {tmp}/robots", 1, "1 of 7 robot files ok"),
    # -- bracketed text is printed as written (no rich markup)
    ("check {tmp}/robots/limits.yaml", 1, "line 4: joint L1.shoulder: limits_deg: expected [low, high] in degrees"),
    ("check {tmp}/robots/ramp.yaml", 1, "line 9: gait.ramp_in_min_s: must be positive (seconds), got 0"),
    ("check {tmp}/[lab]/r.yaml", 1, "[lab]/r.yaml: 1 problem"),
    ("show {tmp}/robots/typo.yaml", 1, "typo.yaml: 1 problem"),
    ("check {tmp}/ids/spaced.yaml", 1, "line 2: robot_id: expected a short name for this physical robot (letters, "
                                       "digits, '.', '_', '-'; e.g. lab2), got 'lab 2'"),
    ("read hexapod --dry-run --robot-id a/b", 1, "--robot-id: expected a short name for this physical robot"),
    # -- gait parameters
    ("show hexapod --D 0.7", 1, "error: use --D 0.5: hexapod walks only at D = 0.5 (got D = 0.7)"),
    ("hexapod --dry-run --D 0.7", 1, "error: use --D 0.5"),
    ("predict hexapod --phi 1.5",2, "phase lag"),
    ("predict hexapod --D 0",2, "duty factor"),
    ("show hexapod --body rule --phase-offset 1",2, "cannot be combined"),
    ("predict hexapod --body gm --phase-offset 1.0",2, "cannot be combined"),
    ("table hexapod --samples 0",2, "--samples must be at least 1"),
    # -- run options
    ("hexapod --dry-run --cycles 0",2, "--cycles must be at least 1"),
    ("hexapod --silent 3",2, "add --dry-run"),
    ("hexapod --dry-run --quiet --log-dir {tmp}/a.txt",2, "--log-dir {tmp}/a.txt is a file, not a folder"),
    ("hexapod --dry-run --quiet --log-dir /proc/gaitrun-runs", 1, "--log-dir /proc/gaitrun-runs: cannot create"),
    ("hexapod --dry-run --quiet -o /proc/gaitrun-runs", 1, "--log-dir /proc/gaitrun-runs: cannot create"),
    ("myriapod --dry-run --quiet --silent 3,17 --log-dir {tmp}/runs", 1,
     "missing servos P2.lift (ID 3), body1 (ID 17); check the servos' power and cables, the baud rate (1000000 bps) "
     "and their IDs with `gaitrun servo scan`"),
    ("hexapod --dry-run --quiet --silent 99 --log-dir {tmp}/runs",2, "--silent: hexapod has no servo with ID 99"),
    ("virtual-bus hexapod --silent 40,41",2, "--silent: hexapod has no servo with IDs 40, 41 (its IDs: 1-8)"),
    ("hexapod --dry-run --quiet --hardware-error 3:overlod", 2, "unknown hardware error 'overlod' (did you mean"),
    ("virtual-bus quadruped --lose 7:soon", 2, "--lose 7:soon: trigger 'soon': expected S (seconds, wall clock), "
                                               "torque-on, torque-on+N, goals:N or packets:N, e.g. torque-on+50"),
    ("virtual-bus quadruped --lose 7", 2, "--lose 7: expected ID:WHEN, e.g. 4:torque-on+50"),
    ("hexapod --dry-run --quiet --unplug-after torque-on+x", 2, "--unplug-after torque-on+x: trigger 'torque-on+x': "
                                                                 "expected S"),
    ("virtual-bus quadruped --hardware-error 10:overheating:goals:0", 2, "trigger: N must be a whole number >= 1"),
    ("virtual-bus quadruped --unplug-after -3", 2, "--unplug-after -3: a trigger time must be >= 0 s, not -3"),
    ("virtual-bus quadruped --stall-for 2", 2, "--stall-for says how long the reader stalls: add --stall-reading WHEN"),
    ("virtual-bus quadruped --stall-reading soon", 2, "--stall-reading: trigger 'soon': expected S"),
    ("virtual-bus quadruped --stall-reading 1 --stall-for 0", 2, "--stall-for must be a positive number of seconds"),
    ("virtual-bus quadruped --xl320-shutdown torque-limt", 2, "(did you mean 'torque-limit'?)"),
    # -- mechanics
    ("map hexapod --grid 1",2, "--grid"),
    # the sweeps (map, campaign fit-model, campaign suggest): --jobs and --scheduler refused alike, before any file
    *[(f"{sweep} --jobs 0", 2, "--jobs must be at least 1, got 0") for sweep in SWEEPS],
    *[(f"{sweep} --scheduler nonsense://x", 2, NO_SCHEDULER) for sweep in SWEEPS],
    ("map hexapod --grid 2 --out {tmp}/a.txt",2, "is a file, not a folder"),
    ("map hexapod --grid 2 --out /proc/gaitrun-map", 1, "--output /proc/gaitrun-map: cannot create the folder"),
    ("heightmap hexapod --out x.txt",2, ".png"),
    ("heightmap hexapod --out {tmp}/missing/h.png", 1, "folder {tmp}/missing does not exist"),
    ("heightmap hexapod -o {tmp}",2, "must name a .png file"),
    ("table hexapod -o {tmp}/missing/g.csv", 1, "folder {tmp}/missing does not exist"),
    ("table hexapod -o {tmp}",2, "is a folder: give a file name"),
    ("analyze {tmp}/truncated.csv --robot hexapod --plot {tmp}/missing/p.png", 1, "folder {tmp}/missing does not"),
    # -- bench commands: an output that cannot be written is refused before the user is asked anything
    ("calibrate hexapod --dry-run -o {tmp}/a.txt/cal.yaml", 1, "-o/--output {tmp}/a.txt/cal.yaml: {tmp}/a.txt is a "
                                                               "file, not a folder"),
    ("calibrate hexapod --dry-run -o {tmp}/missing/cal.yaml", 1, "folder {tmp}/missing does not exist"),
    ("calibrate hexapod --dry-run -o {tmp}", 2, "-o/--output {tmp} is a folder: give a file name"),
    # -- bus and ports
    ("scan --port /dev/nope --ids 1", 1, "cannot open /dev/nope: no such port"),
    ("scan --port /dev/null --ids 1", 1, "cannot open /dev/null: it is not a serial adapter; `gaitrun ports` lists"),
    ("scan --port /dev/tty --ids 1", 1, "cannot open /dev/tty: no such device (not a serial adapter, or unplugged)"),
    ("hexapod --port /dev/null --yes --quiet --log-dir {tmp}/runs", 1, "cannot open /dev/null: it is not a serial"),
    ("virtual-bus quadruped --hardware-error 99:overload", 2, "no servo with ID 99"),
    # -- tracking files
    ("inspect {tmp}/truncated.csv", 3, "truncated.csv line 9: expected 3 cells as in the header, got 2"),
    ("analyze {tmp}/truncated.csv --robot hexapod", 3, "truncated.csv line 9"),
    ("analyze {tmp}/nothere.csv --robot hexapod", 3, "nothere.csv"),
    ("analyze {tmp}/truncated.csv",2, "which robot? give it first: ROBOT TAKE.csv"),
    ("analyze hexapod {tmp}/truncated.csv --robot hexapod",2, "give the robot once"),
    ("fit {tmp}/run --robot hexapod", 3, "has no present.csv (the run read no angles back): re-run with --readback"),
    ("fit {tmp}/no_t.csv --robot quadruped", 3, "no_t.csv line 1: expected a header with a time column 't'"),
    ("fit {tmp}/oops.csv --robot quadruped", 3, "oops.csv line 3, column 2 (L1.shoulder): expected a number"),
    ("inspect {tmp}/binary.csv", 3, "binary.csv: is a binary file (NUL bytes), not a CSV file"),
    ("fit {tmp}/binary.csv", 3, "binary.csv: is a binary file (NUL bytes), not a CSV file"),
    ("inspect {tmp}/backwards.csv", 3, "backwards.csv line 10: frame 0 after frame 1: the frame number goes backwards"),
    ("fit {tmp}/animal.csv", 3, "expected shoulder columns named L1.shoulder, R1.shoulder, ... (or --robot"),
    # -- campaigns
    ("campaign run {tmp}/bad_campaign.yaml --dry-run", 2, "grid {'phi': 1.2}: lateral phase lag phi must be within [0, 1), got 1.2"),
    ("campaign run {tmp}/nothere.yaml --dry-run", 2, "nothere.yaml: cannot read"),
    ("campaign analyze {tmp} --takes {tmp}", 2, "expected a campaign folder with campaign.csv"),
    ("campaign analyze {tmp}", 2, "expected a campaign folder with campaign.csv"),  # --takes: only without mocap.csv
    ("campaign run {tmp}/mocap_campaign.yaml --dry-run", 2, "mocap must be Motive's HOST[:PORT] (e.g. mocap: "),
    ("campaign run {tmp}/virtual_campaign.yaml --port /dev/null", 1, "mocap: virtual simulates the motion capture "
                                                                     "of a dry run: add --dry-run"),
    # -- live motion capture
    ("hexapod --mocap virtual", 1, "--mocap virtual simulates the motion capture of a dry run: add --dry-run"),
    ("hexapod --dry-run --mocap virtual --mocap-swap-every 1", 1, "--mocap-swap-every must be 2 or more frames"),
    ("hexapod --dry-run --mocap virtual --mocap-untracked-for 0", 1, "--mocap-untracked-for must be more than 0 s"),
]


# Cases also run as a process: every exit code (2: arguments, 1: refusals, 3: tracking files) and every
# kind of ending main() turns into one line (argparse, GaitrunError, a port, an OSError of a folder).
IN_A_PROCESS = {"scna", "show hexapod --bdy rule", "hexapd --dry-run", "scan --port /dev/null --ids 1",
                "hexapod --dry-run --quiet --log-dir /proc/gaitrun-runs", "inspect {tmp}/truncated.csv"}


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad_input")
    for name, text in FILES.items():
        (tmp / name).parent.mkdir(exist_ok=True)
        (tmp / name).write_text(text)
    return tmp


def gaitrun(args: list[str], cwd, **kw) -> subprocess.CompletedProcess:
    """``python -m gaitrun ARGS`` in its own process, at 80 columns."""
    env = {**os.environ, "COLUMNS": "80", "PYTHONWARNINGS": "ignore"}
    kw.setdefault("stdin", subprocess.DEVNULL)  # a command that asks gets EOF, never the terminal
    return subprocess.run([sys.executable, "-m", "gaitrun", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=120, **kw)


@pytest.fixture
def cli(capsys, monkeypatch, simulated_runs):
    """``cli(args, cwd)``: ``gaitrun.cli.main(args)`` in this process, in ``cwd``, at 80 columns, as a
    CompletedProcess (its exit code, what it printed). An exception leaving main fails the test (the
    traceback a process would print); argparse's SystemExit is the exit code. Runs stream on a
    simulated clock (conftest)."""
    monkeypatch.setenv("COLUMNS", "80")

    def run(args: list[str], cwd) -> subprocess.CompletedProcess:
        monkeypatch.chdir(cwd)
        capsys.readouterr()  # what came before is not this command's
        try:
            code = main(list(args))
        except SystemExit as stop:
            code = stop.code
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(["gaitrun", *args], code, out, err)

    return run


def check_one_line(proc: subprocess.CompletedProcess, code: int, fragment: str) -> None:
    """No traceback, exit ``code``, ``fragment`` on one line."""
    out = proc.stdout + proc.stderr
    assert "Traceback" not in out, out
    assert proc.returncode == code, out
    assert any(fragment in line for line in (proc.stderr + proc.stdout).splitlines()), proc.stderr


def argv_of(args: str, scratch: Path) -> list[str]:
    return [a.replace("{tmp}", str(scratch)) for a in args.split()]


@pytest.mark.parametrize("args, code, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_a_nonzero_exit(args, code, fragment, scratch, cli, short_reply_timeout):
    check_one_line(cli(argv_of(args, scratch), cwd=scratch), code, fragment.replace("{tmp}", str(scratch)))


PROCESS_CASES = [c for c in CASES if c[0] in IN_A_PROCESS]


@pytest.mark.parametrize("args, code, fragment", PROCESS_CASES, ids=[c[0] for c in PROCESS_CASES])
def test_bad_input_is_one_line_and_a_nonzero_exit_of_the_process(args, code, fragment, scratch):
    """The process's own stderr and exit status: no traceback reaches them, whatever main() does."""
    check_one_line(gaitrun(argv_of(args, scratch), cwd=scratch), code, fragment.replace("{tmp}", str(scratch)))


def test_every_process_case_is_a_case():
    assert IN_A_PROCESS == {c[0] for c in PROCESS_CASES}


@pytest.mark.parametrize("value", ["fast", "0", "-5", "1e9"])
def test_a_bad_pty_latency_allowance_is_one_line(value, scratch, cli, monkeypatch):
    """GAITRUN_PTY_LATENCY_MS (the reply latency allowed on a virtual bus's pty) must be a number of ms."""
    monkeypatch.setenv("GAITRUN_PTY_LATENCY_MS", value)
    check_one_line(cli(["quadruped", "--dry-run", "--cycles", "1", "--yes"], cwd=scratch), 1,
                   f"GAITRUN_PTY_LATENCY_MS={value!r}: give the reply latency")


def test_rehearsed_faults_do_not_fail_the_set_up(scratch, cli):
    """30 % lost replies are what streaming rehearses: verify and configure retry through them. With
    the normal reply timeout: a late reply on a loaded machine counts as one more lost one."""
    for seed in ("1", "2", "3"):
        proc = cli(["hexapod", "--dry-run", "--drop-rate", "0.3", "--seed", seed, "--cycles", "1", "--quiet",
                    "-o", str(scratch / "drops")], cwd=scratch)
        assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr


def test_fit_reads_a_runs_ticks_csv(scratch, cli):
    """The runner's own ticks.csv: the commanded gait comes back (walk D = 3/4, Phi = 1/4; the rule's
    phi_bc = (1/2 - Phi) pi)."""
    out = scratch / "walk"
    proc = cli(["quadruped", "--D", "0.75", "--phi", "0.25", "--body", "rule", "--dry-run", "--cycles", "3",
                "--quiet", "-o", str(out)], cwd=scratch)
    assert proc.returncode == 0, proc.stderr
    (run,) = out.iterdir()
    proc = cli(["fit", str(run / "ticks.csv"), "--robot", "quadruped", "--json"], cwd=scratch)
    assert proc.returncode == 0, proc.stderr
    fit = json.loads(proc.stdout)
    assert fit["D"]["value"] == pytest.approx(0.75, abs=1e-3) and fit["phi"]["value"] == pytest.approx(0.25, abs=1e-3)
    assert fit["phase_bc"]["value"] == pytest.approx(0.25 * math.pi, abs=1e-3)


def test_ctrl_c_during_map_is_one_line_and_ends_the_workers(scratch):
    """SIGINT reaches the whole process group on a terminal; here it goes to the parent, whose pool
    workers must not linger: the command ends with one line and exit 130 instead of finishing the map."""
    env = {**os.environ, "COLUMNS": "80"}
    proc = subprocess.Popen([sys.executable, "-m", "gaitrun", "map", "hexapod", "--grid", "40", "--jobs", "2",
                             "-o", str(scratch / "map")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=scratch, env=env,
                            # as from a shell: SIGINT at its default (a test before may leave it ignored here)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60  # wait for the pool's workers (start-up is slow under load)
    while time.monotonic() < deadline and not subprocess.run(["pgrep", "-P", str(proc.pid)],
                                                               capture_output=True).stdout.strip():
        time.sleep(0.2)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)  # the 40 x 40 map itself takes minutes
    assert proc.returncode == 130 and "Traceback" not in err + out
    assert err.strip() == "interrupted: stopped by Ctrl-C"
    assert not (scratch / "map" / "hexapod_map.csv").exists()


def test_a_run_that_fails_before_streaming_leaves_no_run_lookalike(scratch, cli, short_reply_timeout):
    """Failing before torque on: meta.json with the reason, events.jsonl and the robot file's copy;
    no ticks.csv. Refused arguments leave no folder at all."""
    out = scratch / "failed"
    proc = cli(["myriapod", "--dry-run", "--quiet", "--silent", "3", "-o", str(out)], cwd=scratch)
    assert proc.returncode == 1
    (run,) = out.iterdir()
    assert sorted(p.name for p in run.iterdir()) == ["events.jsonl", "meta.json", "robot.yaml"]
    meta = json.loads((run / "meta.json").read_text())
    assert meta["stop_reason"].startswith("error: myriapod: missing servos P2.lift (ID 3)")
    assert meta["robot_copy"] == "robot.yaml"
    from gaitrun.robots.loader import robots_dir

    assert (run / "robot.yaml").read_bytes() == (robots_dir() / "myriapod.yaml").read_bytes()
    kinds = [json.loads(line)["kind"] for line in (run / "events.jsonl").read_text().splitlines()]
    assert "torque_on" not in kinds and kinds[-1] == "stop"
    refused = scratch / "refused"
    assert cli(["myriapod", "--dry-run", "--quiet", "--silent", "99", "-o", str(refused)],
               cwd=scratch).returncode == 2
    assert not refused.exists() or not any(refused.iterdir())


def test_run_logs_have_no_negative_zero(scratch, cli):
    """A straight back (body1 = 0) and lifts at 0 in stance: zeros everywhere, written without a sign."""
    from gaitrun.runner.runlog import decimals, signless_zeros

    assert decimals([-1e-9, -0.00004, -10.0, float("nan")]) == "0.0000,0.0000,-10.0000,nan"
    assert signless_zeros("-0.000001,gait,-0.0000,-0.0000,-0.0000,-0.00001,0,1") == \
        "-0.000001,gait,0.0000,0.0000,0.0000,-0.00001,0,1"
    out = scratch / "zeros"
    proc = cli(["quadruped", "--dry-run", "--quiet", "--cycles", "1", "--body", "none", "--readback", "20",
                "-o", str(out)], cwd=scratch)
    assert proc.returncode == 0, proc.stderr
    (run,) = out.iterdir()
    for name in ("ticks.csv", "present.csv"):
        cells = [c for line in (run / name).read_text().splitlines()[1:] for c in line.split(",")]
        assert "0.0000" in cells and "-0.0000" not in cells, name


def test_plotting_without_matplotlib_is_one_line(scratch):
    """matplotlib made unimportable: every plotting command says how to install it (brackets kept)."""
    block = "import sys; sys.modules['matplotlib'] = None; from gaitrun.cli import main; sys.exit(main(sys.argv[1:]))"
    take = str(Path(__file__).parent / "fixtures" / "optitrack" / "motive-1.23-quaternion-dropout.csv")
    for argv in (["map", "hexapod", "--grid", "2", "--jobs", "1", "-o", str(scratch / "nompl")],
                 ["heightmap", "hexapod", "--grid", "8", "-o", str(scratch / "nompl.png")],
                 ["analyze", "hexapod", take, "-o", str(scratch / "nompl-take.png")]):
        proc = subprocess.run([sys.executable, "-c", block, *argv], capture_output=True, text=True, cwd=scratch,
                              env={**os.environ, "COLUMNS": "80"}, timeout=120)
        assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and "matplotlib" in proc.stderr
        assert "pip install" in proc.stderr and "[plot]" in proc.stderr, proc.stderr


def test_shipped_names_in_any_case_win_over_a_folder_of_that_name(scratch, cli):
    """`hexapod` is the shipped robot even with a folder `hexapod/` here; `./hexapod` is that path."""
    here = scratch / "names"
    (here / "hexapod").mkdir(parents=True, exist_ok=True)
    for name in ("hexapod", "HexaPod"):
        proc = cli(["check", name, "--json"], cwd=here)
        assert proc.returncode == 0 and json.loads(proc.stdout)[0]["robot"] == "hexapod", proc.stderr
    proc = cli(["show", "./hexapod"], cwd=here)
    assert proc.returncode == 1 and "hexapod: 1 problem" in proc.stderr and "is a folder" in proc.stderr
