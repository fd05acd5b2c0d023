"""What a command imports (issue 26, "Startup and import"): building the parsers loads none of
the commands' heavy modules, and a command loads only what its run needs. Each case runs in a
fresh interpreter and reads its ``sys.modules``: it asserts which modules were loaded, not how
long anything took."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from test_tracking_metrics import synthetic_take

# loaded by no parser: plotting, the model fit's scipy, the SDK and the serial port, the Motive
# reader, the runner's session, the bus, rich's live displays, pandas
HEAVY = ("matplotlib", "scipy", "pandas", "dynamixel_sdk", "serial", "rich.live", "rich.progress",
         "gaitrun.tracking.motive", "gaitrun.runner.experiment", "gaitrun.driver.bus", "gaitrun.driver.sdk_link")


def loaded_after(code: str, *args: str, heavy: tuple[str, ...] = HEAVY) -> list[str]:
    """The modules of ``heavy`` (and their submodules) in sys.modules after ``code`` ran in a fresh interpreter."""
    probe = (f"import json, sys\n{code}\n"
             f"print(json.dumps(sorted(m for m in sys.modules if any(m == h or m.startswith(h + '.') "
             f"for h in {heavy!r}))))")
    out = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, check=True).stdout
    return json.loads(out.splitlines()[-1])


def test_building_every_commands_parser_loads_no_heavy_module():
    code = ("from gaitrun.cli import COMMANDS, build_parser\n"
            "for name in COMMANDS:\n"
            "    parser, module = build_parser(name)\n"
            "    assert module is not None and module.__name__.endswith(name.replace('-', '_'))")
    assert loaded_after(code) == []


def test_the_reference_renders_without_heavy_modules():
    """docs/commands.md is every parser's text: rendering it needs no command's run."""
    assert loaded_after("from gaitrun.reference import render\nrender()") == []


@pytest.mark.parametrize("argv", [["predict", "hexapod", "--json"], ["show", "quadruped", "--json"],
                                  ["check", "hexapod"], ["--help"], ["scan", "--help"]])
def test_commands_that_read_no_take_load_no_heavy_module(argv):
    code = ("import contextlib, io, sys\nfrom gaitrun.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        code = main(sys.argv[1:])\n    except SystemExit as stop:\n        code = stop.code\n"
            "assert code == 0, code")
    assert loaded_after(code, *argv) == []


def test_analyze_fills_gaps_without_scipy(tmp_path):
    """The take's gap is slerped (quaternion in numpy): analyze reads and analyses without scipy,
    and without the mechanics model (only a plot's model line needs it)."""
    take = tmp_path / "walk.csv"
    take.write_bytes(synthetic_take(name="hexapod", bl_per_cycle=0.3, freq=0.5, gaps=[(5.8, 5.85)]))
    code = ("import contextlib, io, json, sys\nfrom gaitrun.cli import main\nout = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n    assert main(sys.argv[1:]) == 0\n"
            "report = json.loads(out.getvalue())\n"
            "assert report['cycles'] and report['filled_frames'] > 0, report.keys()")
    loaded = loaded_after(code, "analyze", str(take), "--robot", "hexapod", "--freq", "0.5", "--json",
                          heavy=(*HEAVY, "gaitrun.gaits.mechanics"))
    assert loaded == ["gaitrun.tracking.motive"]  # the reader, and nothing heavier


def test_a_dry_run_without_motion_capture_loads_no_scipy_and_no_mocap(tmp_path):
    """A run's motion capture is loaded only with --mocap: before, every run imported the virtual
    Motive (and with it scipy.spatial.transform): ~0.3 s of CPU per `gaitrun ROBOT` start."""
    from quick_robot import quick_robot

    code = ("import sys\nfrom gaitrun.cli import main\n"
            "assert main(sys.argv[1:]) == 0")
    mocap = ("gaitrun.tracking.virtual_motive", "gaitrun.tracking.natnet_client", "gaitrun.runner.mocap_recorder")
    loaded = loaded_after(code, quick_robot("hexapod"), "--dry-run", "--cycles", "1", "--freq", "1", "--quiet",
                          "-o", str(tmp_path), heavy=("scipy", "matplotlib", "pandas", *mocap))
    assert loaded == []


def _threads_after_a_command(env_value: str | None) -> int:
    """The threads of a fresh interpreter after `gaitrun predict hexapod --json` ran in it, with
    OPENBLAS_NUM_THREADS unset or set to ``env_value``."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if env_value is not None:
        env["OPENBLAS_NUM_THREADS"] = env_value
    code = ("import contextlib, io, os\nfrom gaitrun.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['predict', 'hexapod', '--json']) == 0\n"
            "import numpy\nprint(len(os.listdir('/proc/self/task')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    return int(out.splitlines()[-1])


def test_a_command_runs_numpy_with_one_blas_thread_unless_the_user_chose():
    """OpenBLAS starts a thread per core, which only spins for the model's small matrices and
    competes with the runner's ticks on a 2-core bench computer: a command asks for one, and a
    user's own OPENBLAS_NUM_THREADS is kept (2: one thread more)."""
    own = _threads_after_a_command(None)
    assert own == _threads_after_a_command("1")
    assert _threads_after_a_command("2") == own + 1


def test_a_bench_commands_process_starts_without_numpy():
    """Robot files are loaded and checked in Python floats, and numpy comes with the first array:
    a scan, a torque-off and the virtual bus itself run without numpy's import (~0.1 s of CPU each;
    the tests start ~46 `virtual-bus` processes)."""
    code = ("import contextlib, io\nfrom gaitrun.cli import main\nfrom gaitrun.driver.virtual import VirtualBus\n"
            "from gaitrun.robots import load_robot\n"
            "robot = load_robot('quadruped')\nassert robot.joint('L1.lift').tick_limits[0] < robot.joint('L1.lift').tick_limits[1]\n"
            "with VirtualBus.from_robot(robot) as vb, contextlib.redirect_stdout(io.StringIO()):\n"
            "    assert main(['scan', '--port', vb.port, '--ids', '9-10', '--protocol', '1']) == 0\n"
            "    assert main(['torque', 'quadruped', 'off', '--port', vb.port]) == 0")
    assert loaded_after(code, heavy=("numpy",)) == []
