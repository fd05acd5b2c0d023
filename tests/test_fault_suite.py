"""Every way a run can end, as on the bench: the virtual bus in its own process
(``gaitrun virtual-bus ROBOT …`` prints ``port: PATH``), the run as a real ``gaitrun``
subprocess, signals at each stage, then Torque Enable of every servo read with the raw
dynamixel_sdk, the exit code, ``stop_reason`` in meta.json, and the ends of ticks.csv and
events.jsonl checked. Only SIGKILL and a lost adapter may leave torque on.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler
from quick_robot import quick_robot
from raw_sdk import PatientPort

from gaitrun.robots import load_robot

ROBOT_NAME = "quadruped"  # 8 XL-320 (Protocol 2.0) and 1 AX-12A (Protocol 1.0): both protocols
ROBOT = quick_robot(ROBOT_NAME)  # its file with 0.3 s ramp minimums: ramps as fast as the speed limit allows
GAIT = ["--D", "0.5", "--phi", "0.3", "--freq", "1"]  # the file says 0.5 Hz; its servos turn fast enough for 1.24
JOINTS = [(j.id, j.protocol, j.name) for j in load_robot(ROBOT).joints]
TIMEOUT = 60
# Event-triggered faults of the virtual bus come this many goal positions after torque-on: at
# --rate 50, after the ramp in (47 ticks: 35 deg at the 60 deg/s ramp speed limit, above the
# quick file's 0.3 s minimum) and 1 s into the gait, on any machine.
MID_GAIT = 100


@contextlib.contextmanager
def virtual_bus(*faults: str):
    """``gaitrun virtual-bus quadruped FAULTS…`` in its own process; yields the pty path."""
    with virtual_bus_process(*faults) as (port, _):
        yield port


@contextlib.contextmanager
def virtual_bus_process(*args: str, stderr=subprocess.PIPE):
    """``gaitrun virtual-bus quadruped ARGS…`` in its own process; yields (the pty path, the process,
    whose further stdout lines are the events it reports). Ended with SIGINT, as a user ends it."""
    proc = subprocess.Popen([sys.executable, "-m", "gaitrun", "virtual-bus", ROBOT, *args],
                            stdout=subprocess.PIPE, stderr=stderr, text=True, bufsize=1)
    try:
        line = proc.stdout.readline()
        assert line.startswith("port: "), (line, proc.stderr.read() if proc.stderr and proc.poll() is not None else "")
        yield line.split(": ", 1)[1].strip(), proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def torque_enable(port: str, tries: int = 6) -> dict[int, int | None]:
    """Torque Enable of every servo, read with the raw SDK (None: no answer in ``tries`` reads).

    The value is what the tests assert; a read that gets no answer (a reply of the run's last
    request still arriving, or the machine's load: the virtual bus is another process, so no
    event says it has answered) is asked again rather than taken as the state. A servo that is
    silent on purpose costs ``tries`` reply timeouts (~0.6 s).
    """
    ph = PatientPort(port)
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    out: dict[int, int | None] = {}
    try:
        for servo_id, protocol, _ in JOINTS:
            out[servo_id] = None
            for _ in range(tries):
                value, result, _err = PacketHandler(protocol).read1ByteTxRx(ph, servo_id, 24)
                if result == COMM_SUCCESS:
                    out[servo_id] = value
                    break
    finally:
        ph.closePort()
    return out


class Runner:
    """One ``gaitrun quadruped … --port PATH`` subprocess (or, with ``replay``, ``gaitrun replay
    RUN_DIR --port PATH``) and its run folder."""

    def __init__(self, port: str, log_dir: Path, *args: str, yes: bool = True, stdin=None,
                 replay: Path | None = None):
        self.log_dir = log_dir
        what = [ROBOT, *GAIT] if replay is None else ["replay", str(replay)]
        cmd = [sys.executable, "-m", "gaitrun", *what, "--port", port, "--log-dir", str(log_dir),
               "--quiet", *(["--yes"] if yes else []), *args]
        self.proc = subprocess.Popen(cmd, stdin=stdin if stdin is not None else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    @property
    def run_dir(self) -> Path | None:
        dirs = sorted(self.log_dir.glob("*-" + ROBOT_NAME + "*"))
        return dirs[-1] if dirs else None

    def events(self) -> list[dict]:
        d = self.run_dir
        if d is None or not (d / "events.jsonl").exists():
            return []
        lines = (d / "events.jsonl").read_text().splitlines()
        return [json.loads(x) for x in lines if x.endswith("}")]

    def wait_for(self, kind: str, message: str | None = None, timeout: float = TIMEOUT) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(e["kind"] == kind and (message is None or e["message"] == message) for e in self.events()):
                return
            if self.proc.poll() is not None:
                raise AssertionError(f"runner ended before {kind} {message}: {self.proc.stderr.read()}")
            time.sleep(0.02)
        raise AssertionError(f"no {kind} {message} event within {timeout} s")

    def read_until(self, text: str, timeout: float = TIMEOUT) -> str:
        """Read the runner's stdout until ``text`` appears (the rest stays for :meth:`finish`)."""
        import select

        fd, got, deadline = self.proc.stdout.fileno(), b"", time.monotonic() + timeout
        while text.encode() not in got:
            assert time.monotonic() < deadline and self.proc.poll() is None, got.decode(errors="replace")
            if select.select([fd], [], [], 0.1)[0]:
                got += os.read(fd, 4096)
        self.early_out = got.decode()
        return self.early_out

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def finish(self) -> tuple[int, str, str]:
        out, err = self.proc.communicate(timeout=TIMEOUT)
        return self.proc.returncode, getattr(self, "early_out", "") + out, err

    def meta(self) -> dict:
        return json.loads((self.run_dir / "meta.json").read_text())


def check_logs(run: Runner) -> tuple[dict, list[dict]]:
    """meta.json finished; events.jsonl whole lines ending with ``stop``; ticks.csv whole rows."""
    meta = run.meta()
    assert meta["stop_reason"] != "running" and "end_time" in meta
    text = (run.run_dir / "events.jsonl").read_text()
    assert text.endswith("\n")
    events = [json.loads(line) for line in text.splitlines()]
    assert events[-1]["kind"] == "stop" and events[-1]["message"] == meta["stop_reason"]
    ticks = run.run_dir / "ticks.csv"
    if ticks.exists():
        raw = ticks.read_text()
        assert raw.endswith("\n")
        rows = list(csv.reader(raw.splitlines()))
        assert all(len(r) == len(rows[0]) for r in rows[1:])
        if len(rows) > 1:
            assert rows[-1][1] in ("ramp_in", "gait", "ramp_out")
    return meta, events


def kinds(events: list[dict]) -> list[str]:
    return [e["kind"] for e in events]


def streaming_when_it_ended(events: list[dict]) -> bool:
    """Torque went on and the gait stage began before the run stopped (a fault at
    ``torque-on+MID_GAIT`` hit the gait, not the set-up or the ramp in)."""
    return "torque_on" in kinds(events) and "gait" in [e["message"] for e in events if e["kind"] == "stage"]


# ---- completion ------------------------------------------------------------------------------------
def test_completed_run_ends_with_torque_verified_off(tmp_path):
    with virtual_bus() as port:
        run = Runner(port, tmp_path, "--cycles", "1", "--rate", "50", "--readback", "5")
        code, out, err = run.finish()
        assert code == 0, err
        meta, events = check_logs(run)
        assert meta["stop_reason"] == "completed"
        off = [e for e in events if e["kind"] == "torque_off"]
        assert off and off[-1]["confirmed"] == [i for i, _, _ in JOINTS]
        assert meta["readback_reads"] > 0
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


# ---- signals at each stage -----------------------------------------------------------------------
@pytest.mark.long
def test_interrupted_replay_ends_like_an_interrupted_run(tmp_path):
    """`gaitrun replay` shares the run's ending: Ctrl-C while streaming ramps out, turns torque off,
    exits 130 and says "interrupted" (it once said "error: interrupted" and exited 1)."""
    with virtual_bus() as port:
        recorded = Runner(port, tmp_path / "runs", "--cycles", "3", "--rate", "50")
        code, _, err = recorded.finish()
        assert code == 0, err
        run = Runner(port, tmp_path / "replays", replay=recorded.run_dir)
        run.wait_for("stage", "gait")
        run.signal(signal.SIGINT)
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 130, err
        assert meta["stop_reason"] == "interrupted" and meta["gait"]["replay_of"] == str(recorded.run_dir.resolve())
        assert err.strip().startswith("interrupted:") and str(run.run_dir) in err
        assert "ramp_out" in [e["message"] for e in events if e["kind"] == "stage"]
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT])
def test_signal_while_streaming_ramps_out_and_turns_torque_off(tmp_path, sig):
    with virtual_bus() as port:
        run = Runner(port, tmp_path, "--cycles", "20", "--rate", "50")
        run.wait_for("stage", "gait")
        run.signal(sig)
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 128 + sig  # SIGINT 130, SIGTERM 143, SIGHUP 129, SIGQUIT 131
        assert meta["stop_reason"] == "interrupted" and meta["signal"] == signal.Signals(sig).name
        assert "ramp_out" in [e["message"] for e in events if e["kind"] == "stage"]
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


@pytest.mark.parametrize("kind, message", [("stage", "connect"), ("verified", None)])
def test_interrupt_before_torque_on_never_enables_torque(tmp_path, kind, message):
    """Replies 16 ms late (an FTDI adapter's default latency timer) make verify and configure
    take long enough that the signal lands in them: during verify, during configure."""
    with virtual_bus("--latency", "16") as port:
        run = Runner(port, tmp_path, "--cycles", "2", "--rate", "50")
        run.wait_for(kind, message)
        run.signal(signal.SIGINT)
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 130 and meta["stop_reason"].startswith("interrupted")
        assert "torque_on" not in kinds(events)
        assert not (run.run_dir / "ticks.csv").exists() or len((run.run_dir / "ticks.csv").read_text().splitlines()) <= 1
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


def test_repeated_interrupts_cannot_cut_torque_off_short(tmp_path):
    # a lost torque-off and replies 16 ms late: the verified torque-off takes a few hundred ms
    with virtual_bus("--lose-torque-off", "2", "--latency", "16") as port:
        run = Runner(port, tmp_path, "--cycles", "20", "--rate", "50")
        run.wait_for("stage", "gait")
        for _ in range(40):
            if run.proc.poll() is not None:
                break
            run.signal(signal.SIGINT)
            time.sleep(0.03)
        code, out, err = run.finish()
        assert run.meta()["stop_reason"] != "running", (code, out[-2000:], err[-3000:],
                                                         (run.run_dir / "events.jsonl").read_text()[-3000:])
        meta, events = check_logs(run)
        # 130; or killed by a SIGINT that came after the run had ended (a shell shows that as 130 too)
        assert code in (130, -signal.SIGINT)
        assert meta["stop_reason"] == "interrupted"
        phases = [e["phase"] for e in events if e["kind"] == "signal"]
        assert phases[:2] == ["streaming", "streaming"] and "closing" in phases  # signals during the torque-off
        assert kinds(events).count("torque_off") == 1 and "torque_off_unconfirmed" not in kinds(events)
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


# ---- the prompt -----------------------------------------------------------------------------------
def _prompt_runner(port: str, log_dir: Path) -> tuple[Runner, int]:
    master, slave = os.openpty()
    run = Runner(port, log_dir, "--cycles", "1", "--rate", "50", yes=False, stdin=slave)
    os.close(slave)
    return run, master


def test_prompt_lists_what_moves_and_ctrl_c_aborts_without_torque(tmp_path):
    with virtual_bus() as port:
        run, master = _prompt_runner(port, tmp_path)
        try:
            early = run.read_until("Enable torque and start?")  # the prompt is on screen, nothing drawn over it
            # the model's static-stability warning came before it (D = 0.5 on four legs: two feet down)
            assert early.index("statically unstable") < early.index("Enable torque and start?")
            run.signal(signal.SIGINT)
            code, out, err = run.finish()
        finally:
            os.close(master)
        meta, events = check_logs(run)
        assert code == 130 and "torque_on" not in kinds(events)
        assert "Enable torque and start?" in out
        for _, _, name in JOINTS:
            assert name in out
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


def test_prompt_answered_yes_runs(tmp_path):
    with virtual_bus() as port:
        run, master = _prompt_runner(port, tmp_path)
        try:
            run.read_until("Enable torque and start?")
            os.write(master, b"y\n")
            code, out, err = run.finish()
        finally:
            os.close(master)
        meta, _ = check_logs(run)
        assert code == 0 and meta["stop_reason"] == "completed", err
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


# ---- faults ------------------------------------------------------------------------------------------
def test_lost_torque_off_packet_is_retried_and_confirmed(tmp_path):
    with virtual_bus("--lose-torque-off", "2") as port:
        run = Runner(port, tmp_path, "--cycles", "1", "--rate", "50")
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 0 and meta["stop_reason"] == "completed", err
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


def test_torque_off_that_never_lands_is_named_and_fails(tmp_path):
    with virtual_bus("--lose-torque-off", "1000") as port:
        run = Runner(port, tmp_path, "--cycles", "1", "--rate", "50")
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 1
        assert meta["stop_reason"].startswith("error: torque-off not confirmed")
        assert meta["torque_unconfirmed"] == {str(i): "Torque Enable reads 1" for i, _, _ in JOINTS}
        assert "torque_off" not in kinds(events) and "torque_off_unconfirmed" in kinds(events)
        assert "L1.lift (ID 1)" in err and "still hold torque" in err
        assert torque_enable(port) == {i: 1 for i, _, _ in JOINTS}  # what the log says is true


def test_move_whose_torque_off_never_lands_says_so(tmp_path):
    """`gaitrun move` switches torque on, moves, then switches it off: when that torque-off is never
    confirmed the command fails naming the servo (it once said "torque off" all the same)."""
    with virtual_bus("--lose-torque-off", "1000") as port:
        proc = subprocess.run([sys.executable, "-m", "gaitrun", "move", ROBOT, "L1.lift", "5", "--port", port],
                              capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert "torque-off NOT confirmed" in proc.stderr and "L1.lift (ID 1)" in proc.stderr
        assert "still hold torque" in proc.stderr and "torque off" not in proc.stdout
        assert torque_enable(port)[1] == 1  # what the message says is true


def test_unplugged_adapter_says_torque_could_not_be_confirmed(tmp_path):
    with virtual_bus("--unplug-after", f"torque-on+{MID_GAIT}") as port:
        run = Runner(port, tmp_path, "--cycles", "30", "--rate", "50")
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 1 and "adapter unplugged" in meta["stop_reason"]
        assert streaming_when_it_ended(events)  # the unplug hit the gait, not the set-up
        assert "torque_off" not in kinds(events) and "torque_off_skipped" not in kinds(events)
        unconfirmed = [e for e in events if e["kind"] == "torque_off_unconfirmed"]
        assert unconfirmed and "could not be confirmed" in unconfirmed[-1]["message"]


def test_campaign_trial_whose_torque_off_is_unconfirmed_names_every_servo(tmp_path):
    """A campaign trial on an adapter unplugged mid-gait: the servos whose torque-off could not be
    confirmed are named with what to do (as a run says it), the index records the trial's error,
    and the campaign stops with exit 1."""
    from gaitrun.tracking.campaign_plan import read_index

    plan = tmp_path / "plan.yaml"
    plan.write_text(f"robot: {ROBOT}\ndefaults: {{cycles: 30, rate: 50, trials: 2, D: 0.5}}\ngrid:\n  phi: [0.3]\n")
    with virtual_bus("--unplug-after", f"torque-on+{MID_GAIT}") as port:
        proc = subprocess.run([sys.executable, "-m", "gaitrun", "campaign", "run", str(plan), "--port", port,
                               "--dir", str(tmp_path / "c"), "--yes", "--quiet"],
                              capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    assert proc.returncode == 1, proc.stderr
    assert "torque-off NOT confirmed" in proc.stderr and "still hold torque" in proc.stderr
    assert "L1.lift (ID 1)" in proc.stderr
    first, second = read_index(tmp_path / "c")
    assert "adapter unplugged" in first["status"] and first["run"] and second["status"] == "planned"
    events = [json.loads(x) for x in (tmp_path / "c" / first["run"] / "events.jsonl").read_text().splitlines()]
    assert streaming_when_it_ended(events)  # the unplug hit the first trial's gait


@pytest.mark.long
def test_servo_lost_mid_run_stops_as_a_fault(tmp_path):
    with virtual_bus("--lose", f"7:torque-on+{MID_GAIT}") as port:
        run = Runner(port, tmp_path, "--cycles", "30", "--rate", "50", "--health", "10")
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 1 and streaming_when_it_ended(events)
        assert "servo lost: R2.lift (ID 7)" in meta["stop_reason"]
        assert meta["torque_unconfirmed"].keys() == {"7"}  # it cannot confirm anything any more
        state = torque_enable(port)
        assert state[7] is None and all(v == 0 for i, v in state.items() if i != 7)


def test_hardware_error_mid_run_stops_and_names_the_servo(tmp_path):
    with virtual_bus("--hardware-error", f"10:overheating:torque-on+{MID_GAIT}") as port:
        run = Runner(port, tmp_path, "--cycles", "30", "--rate", "50")
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 1 and "body1 (ID 10)" in meta["stop_reason"] and "overheating" in meta["stop_reason"]
        assert streaming_when_it_ended(events)
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


def test_two_runners_on_one_port(tmp_path):
    """A second run is refused while the first holds the port, and the first then runs undisturbed.
    The first holds it at its torque prompt until the second has been refused (an event, not a
    head start on the clock: a second run's start-up on a loaded machine once outlasted the first)."""
    with virtual_bus() as port:
        first, master = _prompt_runner(port, tmp_path / "a")
        try:
            first.read_until("Enable torque and start?")  # verified and configured: the port is held
            second = Runner(port, tmp_path / "b", "--cycles", "1", "--rate", "50")
            code2, _, err2 = second.finish()
            assert code2 != 0 and f"in use by process {first.proc.pid}" in err2
            os.write(master, b"y\n")
            code1, _, err1 = first.finish()
        finally:
            os.close(master)
        assert code1 == 0, err1
        meta, events = check_logs(first)
        assert meta["stop_reason"] == "completed" and meta["bus_errors"] == 0
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


def test_readback_that_cannot_fit_is_refused_up_front(tmp_path):
    with virtual_bus() as port:
        run = Runner(port, tmp_path, "--rate", "1000", "--readback", "100")
        code, out, err = run.finish()
        assert code == 2 and "no read would ever be made" in err and "Traceback" not in err
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}


def test_too_fast_gait_is_refused_before_anything_moves(tmp_path):
    with virtual_bus() as port:
        run = Runner(port, tmp_path, "--freq", "50")
        code, out, err = run.finish()
        assert code == 2 and "largest frequency that fits" in err
        assert run.run_dir is None  # refused before a run log or the port
