"""The run display at 80 columns in a real pseudo-terminal, piped output, and the final line."""

from __future__ import annotations

import json
import os
import pty
import re
import subprocess
import sys

import numpy as np

from gaitrun.runner.display import WIDTH, RunDisplay, RunState

COLOUR = re.compile(r"\x1b\[[0-9;]*m")  # styles: removed
CONTROL = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b[()][0-9A-Za-z]|\x1b[=>78]")  # cursor moves: line breaks
FIELDS = ("cycle 1.0/1", " Hz", "ms late p99", "bus errors ", "max ", " °C ", "(ID ", "min ", " V ")


def run_in_pty(argv: list[str], columns: int = 80) -> str:
    """Run ``python -m gaitrun ARGV`` on a pty of ``columns`` columns; everything it wrote."""
    pid, fd = pty.fork()
    if pid == 0:  # child: the pty is its terminal
        env = {**os.environ, "COLUMNS": str(columns), "LINES": "24", "TERM": "xterm-256color"}
        env.pop("NO_COLOR", None)
        os.execvpe(sys.executable, [sys.executable, "-m", "gaitrun", *argv], env)
    chunks = []
    while True:
        try:
            data = os.read(fd, 65536)
        except OSError:  # EIO: the child closed the pty
            break
        if not data:
            break
        chunks.append(data)
    os.waitpid(pid, 0)
    os.close(fd)
    return b"".join(chunks).decode("utf-8", "replace")


def screen_lines(raw: str) -> list[str]:
    """The text lines drawn (cursor moves and colours removed; each redraw is its own line)."""
    return [line.rstrip() for line in re.split(r"[\r\n]+", CONTROL.sub("\n", COLOUR.sub("", raw))) if line.strip()]


def test_live_display_fits_80_columns_in_a_pty(tmp_path):
    raw = run_in_pty(["hexapod", "--dry-run", "--cycles", "1", "--rate", "50", "--health", "5",
                      "-o", str(tmp_path)])
    lines = screen_lines(raw)
    assert "Traceback" not in raw
    assert "…" not in raw  # nothing cut with an ellipsis
    progress = [line for line in lines if line.split(" ")[0] in ("connect", "ramp_in", "gait", "ramp_out")]
    vitals = [line for line in lines if line.startswith("bus errors ")]
    assert progress and vitals
    assert all(len(line) <= 80 for line in progress + vitals), [line for line in progress + vitals if len(line) > 80]
    last = progress[-1] + "  " + vitals[-1]
    (run,) = tmp_path.iterdir()
    events = [json.loads(line) for line in open(run / "events.jsonl")]
    if any(e["kind"] == "health" for e in events):  # the last frame shows the last health read
        assert all(f in last for f in FIELDS) and ("overruns " in last or "skipped " in last), last
        assert re.search(r"max \d+ °C P\d\.(lift|shoulder) \(ID \d\)|max \d+ °C body\d \(ID \d\)", vitals[-1])
    else:  # a machine too busy to leave slack for one: the log says why and the frame shows none
        assert any(e["kind"] in ("reads_deferred", "health_failed") for e in events), [e["kind"] for e in events]
        assert vitals[-1].endswith("max –  min –"), vitals[-1]
        assert all(f in last for f in FIELDS[:4]) and ("overruns " in last or "skipped " in last), last
    assert any(line.startswith("completed:") and line.endswith(f"log {run}") for line in lines)


def test_render_keeps_every_field_at_80_columns_with_long_names():
    s = RunState(stage="ramp_out", cycles_done=123.4, cycles=1000, rate_hz=999.9, lateness_p99_ms=12.34,
                 overruns=12345, bus_errors=678, skipped_fraction=0.0,
                 hottest="71 °C P8.shoulder (ID 16)", lowest_voltage="11.9 V vertical7 (ID 14)")
    display = RunDisplay.__new__(RunDisplay)
    display.state = s
    lines = display.render(WIDTH).plain.split("\n")
    assert len(lines) == 2 and all(len(line) <= WIDTH for line in lines), [len(x) for x in lines]
    assert lines[0].startswith("ramp_out ━") and lines[0].endswith(
        "─  cycle 123.4/1000  999.9 Hz  12.34 ms late p99  overruns 12345")
    assert lines[1] == "bus errors 678  max 71 °C P8.shoulder (ID 16)  min 11.9 V vertical7 (ID 14)"


def test_skipped_ticks_take_the_overruns_place_and_the_line_keeps_80_columns():
    """Once ticks are skipped the first line said "overruns N  skipped x %" and outgrew 80 columns."""
    s = RunState(stage="gait", cycles_done=123.4, cycles=1000, rate_hz=999.9, lateness_p99_ms=12.34,
                 overruns=12345, bus_errors=678, skipped_fraction=0.0123,
                 hottest="71 °C P8.shoulder (ID 16)", lowest_voltage="11.9 V vertical7 (ID 14)")
    display = RunDisplay.__new__(RunDisplay)
    display.state = s
    first, vitals = display.render(WIDTH).plain.split("\n")
    assert len(first) <= WIDTH and first.endswith("12.34 ms late p99  skipped 12345 (1.2%)"), first
    assert "overruns" not in first and vitals.startswith("bus errors 678")
    s.stage, s.overruns, s.skipped_fraction = "ramp_out", 10 ** 9, 0.999  # longer than the bar can give way to
    assert all(len(line) <= WIDTH for line in display.render(WIDTH).plain.split("\n"))


def test_piped_output_is_one_line_per_cycle_and_quiet_keeps_the_log_line(tmp_path, capsys, monkeypatch, simulated_runs):
    """stdout not a terminal (captured here, in-process, the run on the simulated clock): one line per cycle."""
    from gaitrun.cli import main

    monkeypatch.setenv("COLUMNS", "80")
    code = main(["quadruped", "--dry-run", "--cycles", "3", "--freq", "0.6", "--rate", "50", "-o", str(tmp_path / "a")])
    out, err = capsys.readouterr()
    assert code == 0, err
    gait_lines = [line for line in out.splitlines() if line.startswith("gait: cycle")]
    assert [int(float(line.split()[2].split("/")[0])) for line in gait_lines] == [0, 1, 2]  # one per cycle
    (run,) = (tmp_path / "a").iterdir()
    assert out.splitlines()[-1].endswith(f"; log {run}")  # not hard-wrapped at 80 columns
    code = main(["quadruped", "--dry-run", "--cycles", "1", "--quiet", "-o", str(tmp_path / "b")])
    out, err = capsys.readouterr()
    (run,) = (tmp_path / "b").iterdir()
    assert code == 0 and out.splitlines() == [out.splitlines()[0]]
    assert out.startswith("completed: ") and out.rstrip().endswith(f"log {run}")


def test_scan_shows_progress_in_a_pty_and_nothing_when_piped():
    from gaitrun.driver.virtual import VirtualBus
    from gaitrun.robots import load_robot

    with VirtualBus.from_robot(load_robot("quadruped")) as vb:
        argv = ["scan", "--port", vb.port, "--protocol", "1"]
        lines = screen_lines(run_in_pty([*argv, "--ids", "0-30"]))
        # the scan caps each reply's wait at 16 ms (most IDs are silent), and this process's virtual
        # bus, beside busy ones, once answered later than that; the piped scan of two IDs allows
        # what the tests' other processes allow, so its count is the servos' and not the load's
        piped = subprocess.run([sys.executable, "-m", "gaitrun", *argv, "--ids", "9-10", "--latency-ms", "150"],
                               capture_output=True, text=True)
    bars = [line for line in lines if line.startswith("scanning Protocol 1.0")]
    assert bars and re.search(r" 31/31 IDs", bars[-1]), lines  # every ID of the range counted
    assert all(len(line) <= 80 for line in bars)
    assert re.search(r"\d servo\(s\) found", " ".join(lines))  # the table after the bar
    assert piped.returncode == 0 and "scanning" not in piped.stdout + piped.stderr
    assert "1 servo(s) found" in piped.stdout and " 10  AX-12A" in piped.stdout  # the quadruped's one AX-12A


def _draws(monkeypatch, tmp_path, *, slack: bool) -> list[tuple[float, bool, str]]:
    """A piped quadruped dry run on the simulated clock: each redraw's (clock, inside a tick, stage);
    ``slack`` False: no redraw ever fits the slack (as at a rate whose slack holds none)."""
    from gaitrun.cli import main
    from gaitrun.runner.experiment import Experiment

    draws, inside = [], [False]
    refresh = RunDisplay.refresh

    def drawn(self, force=False):
        before = self._last
        refresh(self, force)
        if self._last != before and not force:
            draws.append((self._last, inside[0], self.state.stage))

    def in_a_tick(method):
        def tick(self, *args):
            inside[0] = True
            try:
                return method(self, *args)
            finally:
                inside[0] = False
        return tick

    monkeypatch.setattr(RunDisplay, "refresh", drawn)
    monkeypatch.setattr(Experiment, "_gait_tick", in_a_tick(Experiment._gait_tick))
    monkeypatch.setattr(Experiment, "_emit", in_a_tick(Experiment._emit))
    if not slack:
        monkeypatch.setattr(RunDisplay, "fits", lambda self, until: False)
    assert main(["quadruped", "--dry-run", "--cycles", "3", "--freq", "0.5", "--rate", "100", "-o", str(tmp_path)]) == 0
    return draws


def test_the_display_redraws_in_the_slack_and_in_a_tick_only_when_overdue(tmp_path, monkeypatch, capsys,
                                                                         simulated_runs):
    """The display's update (the lateness p99 of the last 500 ticks, every 4th tick at 100 Hz) and
    its redraws were made inside the tick: the dry run's tick CPU p99 read 805-916 µs with the
    display, ~150 µs with --quiet. Both are made in the slack after a tick; a stream whose slack holds
    none updates and redraws in a tick once its display is OVERDUE_S old."""
    from gaitrun.runner.display import OVERDUE_S, REDRAW_S

    draws = _draws(monkeypatch, tmp_path / "slack", slack=True)
    gait = [t for t, _, stage in draws if stage == "gait"]
    assert not any(inside for _, inside, _ in draws)
    assert len(gait) >= 0.9 * (6.0 / REDRAW_S)  # 6 s of gait, a redraw every REDRAW_S
    capsys.readouterr()
    draws = _draws(monkeypatch, tmp_path / "none", slack=False)
    assert draws and all(inside for _, inside, _ in draws)
    gait = [t for t, _, stage in draws if stage == "gait"]
    gaps = np.diff(gait)
    assert len(gait) >= 5 and gaps.min() >= OVERDUE_S - 1e-9 and gaps.max() < OVERDUE_S + 0.05


def test_the_next_stage_shows_the_gaits_last_figures_when_no_update_found_slack(tmp_path, monkeypatch, capsys,
                                                                               simulated_runs):
    """Beside busy processes no redraw fitted the slack: the gait's figures were last updated in a
    tick when overdue (every OVERDUE_S), and the ramp out's first frame said "cycle 0.5/1" after a
    whole cycle. The update that waited for the slack is made when the stage changes, so the ramp
    out shows the gait's last tick: cycle 3.0/3."""
    shown = []
    refresh = RunDisplay.refresh

    def drawn(self, force=False):
        if force:
            shown.append((self.state.stage, f"{self.state.cycles_done:.1f}"))
        refresh(self, force)

    monkeypatch.setattr(RunDisplay, "refresh", drawn)
    monkeypatch.setattr(RunDisplay, "fits", lambda self, until: False)
    from gaitrun.cli import main

    assert main(["quadruped", "--dry-run", "--cycles", "3", "--freq", "0.5", "--rate", "100", "-o", str(tmp_path)]) == 0
    assert ("ramp_out", "3.0") in shown, shown
