"""Every bench command that opens a port ends as a run does, tested as on the bench: the virtual
bus in its own process, the command as a real ``gaitrun`` subprocess, each signal sent on an event
the command itself reports (a line on its output, an event in its run log), then Torque Enable of
every servo read with the raw dynamixel_sdk. Exit codes: 128 + the signal (SIGINT 130, SIGTERM 143,
SIGHUP 129, SIGQUIT 131)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler
from quick_robot import quick_robot
from test_fault_suite import JOINTS, PatientPort, Runner, check_logs, kinds, torque_enable, virtual_bus

ROBOT = ROBOT_NAME = "quadruped"
GAIT_DRAWN = re.compile(rb"cycle (?:0\.[1-9]|[1-9][0-9]*\.[0-9])/20")
QUICK = quick_robot(ROBOT_NAME)  # its file with 0.3 s ramp minimums, for the commands that run a gait
TIMEOUT = 60
ALL_OFF = {i: 0 for i, _, _ in JOINTS}


class Command:
    """``gaitrun ARGS…`` as a subprocess with the driver's INFO log on stderr (``torque on``,
    ``closing: torque off``: the events a test sends its signals on)."""

    def __init__(self, *args: str, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE):
        env = {**os.environ, "GAITRUN_LOG": "info"}
        self.proc = subprocess.Popen([sys.executable, "-m", "gaitrun", *args], stdin=stdin, stdout=stdout,
                                     stderr=stderr, env=env)
        self.out, self.err = bytearray(), bytearray()
        self._changed = threading.Condition()
        self._readers = [threading.Thread(target=self._pump, args=(pipe, buf), daemon=True)
                         for pipe, buf in ((self.proc.stdout, self.out), (self.proc.stderr, self.err)) if pipe]
        for r in self._readers:
            r.start()

    def _pump(self, pipe, buf: bytearray) -> None:
        for chunk in iter(lambda: pipe.read1(4096), b""):
            with self._changed:
                buf.extend(chunk)
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def wait_for(self, text: str) -> None:
        """Until ``text`` is on stdout or stderr (the command's own word that it got there)."""
        with self._changed:
            ok = self._changed.wait_for(lambda: text.encode() in self.out + self.err or self.proc.poll() is not None,
                                        timeout=TIMEOUT)
        assert ok and text.encode() in self.out + self.err, (text, bytes(self.out + self.err).decode()[-3000:])

    def finish(self) -> tuple[int, str, str]:
        code = self.proc.wait(timeout=TIMEOUT)
        for r in self._readers:
            r.join(timeout=TIMEOUT)
        return code, self.out.decode(errors="replace"), self.err.decode(errors="replace")


def user_lines(err: str) -> str:
    """stderr without the driver's log lines."""
    return "\n".join(line for line in err.splitlines() if " gaitrun." not in line)


def raw_torque(port: str, ids, value: int, silent=()) -> None:
    """Torque Enable written with the raw SDK (what a killed command leaves behind); to a
    ``silent`` servo (it hears, never answers) without waiting for a reply."""
    ph = PatientPort(port)
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    try:
        for servo_id, protocol, _ in JOINTS:
            if servo_id in silent:
                assert PacketHandler(protocol).write1ByteTxOnly(ph, servo_id, 24, value) == COMM_SUCCESS
            elif servo_id in ids:  # asked again when no reply came in time (a loaded machine)
                results = []
                while not results or (results[-1] != COMM_SUCCESS and len(results) < 3):
                    results.append(PacketHandler(protocol).write1ByteTxRx(ph, servo_id, 24, value)[0])
                assert results[-1] == COMM_SUCCESS, results
    finally:
        ph.closePort()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT])
def test_move_stopped_by_any_stop_signal_ends_with_torque_off(sig):
    """`move` once relied on Bus.__exit__, which SIGTERM, SIGHUP and SIGQUIT never reach: the joint
    stayed energised and nothing was said."""
    with virtual_bus() as port:
        cmd = Command("move", ROBOT, "L1.lift", "50", "--speed", "5", "--port", port)
        cmd.wait_for("torque on")
        cmd.proc.send_signal(sig)
        code, out, err = cmd.finish()
        assert code == 128 + sig, err
        assert user_lines(err).strip().startswith("interrupted: stopped by")
        assert "torque held" not in out and "Traceback" not in err
        assert torque_enable(port) == ALL_OFF


def test_second_ctrl_c_during_closing_cannot_cancel_the_torque_off():
    """The second Ctrl-C lands in the torque-off itself (replies 16 ms late, the first torque-off
    packets lost: the closing takes a few hundred ms); it once cancelled it before any packet."""
    with virtual_bus("--latency", "16", "--lose-torque-off", "2") as port:
        cmd = Command("move", ROBOT, "L1.lift", "50", "--speed", "5", "--port", port)
        cmd.wait_for("torque on")
        cmd.proc.send_signal(signal.SIGINT)
        cmd.wait_for("closing: torque off")
        for _ in range(3):
            cmd.proc.send_signal(signal.SIGINT)
        code, out, err = cmd.finish()
        assert code == 130, err
        assert "NOT confirmed" not in err
        assert torque_enable(port) == ALL_OFF


def test_hang_up_with_the_terminal_gone_exits_129_with_torque_off():
    """The terminal closes (its master end is gone: every write to it fails with EIO), then SIGHUP:
    output errors must not change the ending (it once exited 1)."""
    with virtual_bus() as port:
        master, slave = os.openpty()
        cmd = Command("move", ROBOT, "L1.lift", "50", "--speed", "5", "--port", port, stdout=slave, stderr=slave)
        os.close(slave)
        seen = b""
        while b"torque on" not in seen:
            chunk = os.read(master, 4096)
            assert chunk, seen
            seen += chunk
        os.close(master)  # the terminal window closes
        cmd.proc.send_signal(signal.SIGHUP)
        code, _, _ = cmd.finish()
        assert code == 129
        assert torque_enable(port) == ALL_OFF


def test_torque_off_reaches_every_servo_when_one_does_not_answer():
    """With R2.lift silent (it hears broadcasts, never answers), `torque off` once stopped at
    "missing servos" and sent nothing: now the others are released and read back, and the silent
    one is named as not answering."""
    with virtual_bus("--silent", "7") as port:
        others = {i for i, _, _ in JOINTS if i != 7}
        raw_torque(port, others, 1, silent={7})
        assert all(v == 1 for i, v in torque_enable(port).items() if i != 7)
        proc = subprocess.run([sys.executable, "-m", "gaitrun", "torque", ROBOT, "off", "--port", port],
                              capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert "R2.lift (ID 7): not answering" in proc.stdout
        assert "L1.lift (ID 1): off (read back)" in proc.stdout
        assert "R2.lift (ID 7)" in proc.stderr and "cut their power" in proc.stderr
        state = torque_enable(port)
        assert state[7] is None and all(state[i] == 0 for i in others)


def test_torque_off_with_lost_packets_reports_what_the_retry_confirmed():
    """The first two torque-off writes never arrive; the retry lands: every servo is reported off
    (it once said "Torque Enable reads 1" and failed although the retry had confirmed them)."""
    with virtual_bus("--lose-torque-off", "2") as port:
        raw_torque(port, {i for i, _, _ in JOINTS}, 1)
        proc = subprocess.run([sys.executable, "-m", "gaitrun", "torque", ROBOT, "off", "--port", port],
                              capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert proc.stdout.count("off (read back)") == len(JOINTS)
        assert torque_enable(port) == ALL_OFF


@pytest.mark.parametrize("command, ready, id1_after", [
    (["monitor", ROBOT, "--rate", "5"], "L1.lift", 1),
    (["calibrate", ROBOT], "Hold the robot in this neutral pose", 0),  # released before its first prompt
    (["setup", ROBOT, "--restart"], "Connect only the servo for", 1),  # nothing touched yet at the prompt
    (["scan", "--ids", "0-252", "--protocol", "1"], "scan: Protocol 1.0", 1),  # pings ID by ID: seconds
    (["servo", "scan", "--protocol", "1"], "scan: Protocol 1.0", 1),
])
def test_every_bench_command_ends_on_sigterm(tmp_path, command, ready, id1_after):
    """Commands that hold the port waiting (a live table, a prompt, a long scan) end on SIGTERM
    with 143 and one line; calibrate has released torque, the others leave it as they found it."""
    with virtual_bus("--latency", "16") as port:
        raw_torque(port, {1, 10}, 1)
        stdin = subprocess.PIPE if command[0] in ("calibrate", "setup") else subprocess.DEVNULL
        extra = ["--progress", str(tmp_path / "setup.json")] if command[0] == "setup" else []
        cmd = Command(*command, *extra, "--port", port, stdin=stdin)
        cmd.wait_for(ready)
        cmd.proc.send_signal(signal.SIGTERM)
        code, out, err = cmd.finish()
        assert code == 143, err
        assert "interrupted: stopped by SIGTERM" in err and "Traceback" not in err
        state = torque_enable(port)
        assert state[1] == id1_after and state[10] == id1_after
        assert all(v == 0 for i, v in state.items() if i not in (1, 10))
        if command[0] == "monitor":
            assert "L1.lift (ID 1), body1 (ID 10) hold torque" in err


@pytest.mark.long
def test_a_command_that_finds_torque_on_says_so_and_a_run_keeps_the_robot_up(tmp_path):
    """After a SIGKILL the servos still hold torque: `read` says so, and the next run keeps their
    torque through configure (nothing in their EEPROM differs) instead of letting the robot sag."""
    with virtual_bus() as port:
        first = Runner(port, tmp_path / "first", "--cycles", "1", "--rate", "50")  # EEPROM as the file says
        assert first.finish()[0] == 0
        raw_torque(port, {i for i, _, _ in JOINTS}, 1)
        proc = subprocess.run([sys.executable, "-m", "gaitrun", "read", ROBOT, "--port", port],
                              capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
        assert proc.returncode == 0 and "L1.lift (ID 1)" in proc.stderr and "hold torque" in proc.stderr
        assert f"gaitrun torque {ROBOT} off" in proc.stderr
        run = Runner(port, tmp_path / "second", "--cycles", "1", "--rate", "50")
        code, out, err = run.finish()
        assert code == 0, err
        meta, events = check_logs(run)
        found = [e for e in events if e["kind"] == "torque_found_on"]
        assert found and found[0]["servos"] == [i for i, _, _ in JOINTS]
        assert "releasing" not in kinds(events)
        configured = next(e for e in events if e["kind"] == "configured")
        assert not any("torque released" in c for c in configured["changes"])
        assert torque_enable(port) == ALL_OFF


@pytest.mark.long
def test_configure_says_it_will_release_a_servo_before_writing_its_eeprom(tmp_path):
    """A servo holding torque whose angle limit differs from the file's must be released for the
    EEPROM write (the XL-320 refuses it with torque on): the run says so before it happens."""
    with virtual_bus() as port:
        first = Runner(port, tmp_path / "first", "--cycles", "1", "--rate", "50")  # EEPROM as the file says
        assert first.finish()[0] == 0
        ph = PatientPort(port)
        assert ph.openPort() and ph.setBaudRate(1_000_000)
        try:
            result, _ = PacketHandler(2.0).write2ByteTxRx(ph, 1, 6, 0)  # XL-320 CW Angle Limit (EEPROM)
            assert result == COMM_SUCCESS
        finally:
            ph.closePort()
        raw_torque(port, {1, 2}, 1)
        run = Runner(port, tmp_path / "second", "--cycles", "1", "--rate", "50")
        code, out, err = run.finish()
        assert code == 0, err
        meta, events = check_logs(run)
        k = kinds(events)
        assert k.index("torque_found_on") < k.index("releasing") < k.index("configured")
        releasing = next(e for e in events if e["kind"] == "releasing")
        assert releasing["servos"] == [1] and "L1.lift (ID 1)" in releasing["message"]
        assert "releasing L1.lift (ID 1)" in err
        configured = next(e for e in events if e["kind"] == "configured")
        assert "L1.lift (ID 1): torque released to write its EEPROM" in configured["changes"]


def test_a_signal_during_the_torque_on_write_is_logged_as_what_happened(tmp_path):
    """The intent is logged before the torque-on write; a signal that lands while it is on the wire
    waits for it, then ends the run as an interrupt while streaming (ramp out, torque off): the log
    never says "torque was never enabled" about a write that went out."""
    with virtual_bus("--latency", "16") as port:
        run = Runner(port, tmp_path, "--cycles", "5", "--rate", "50")
        run.wait_for("torque_on_requested")
        run.signal(signal.SIGINT)
        code, out, err = run.finish()
        meta, events = check_logs(run)
        assert code == 130, err
        assert "torque_on" in kinds(events)
        assert not any("never enabled" in e["message"] for e in events)
        assert torque_enable(port) == ALL_OFF


def test_replay_asks_on_a_terminal_only_and_offers_allow_fast(tmp_path):
    """One confirmation rule for run, campaign and replay: a piped "y" is refused (replay once took
    it); and the speed refusal's advice, --allow-fast, exists for replay too."""
    fast = ["--D", "0.5", "--phi", "0.3", "--freq", "3", "--rate", "50", "--cycles", "1", "--allow-fast"]
    rec = subprocess.run([sys.executable, "-m", "gaitrun", QUICK, *fast, "--dry-run", "-o", str(tmp_path), "--quiet"],
                         capture_output=True, text=True, timeout=TIMEOUT)
    assert rec.returncode == 0, rec.stderr
    (run_dir,) = tmp_path.glob(f"*-{ROBOT_NAME}")

    def replay(*args, stdin=None):
        return subprocess.run([sys.executable, "-m", "gaitrun", "replay", str(run_dir), "-o", str(tmp_path / "r"),
                               "--quiet", *args], input=stdin, capture_output=True, text=True, timeout=TIMEOUT)

    refused = replay("--dry-run")
    assert refused.returncode == 2 and "pass --allow-fast" in refused.stderr
    assert replay("--dry-run", "--allow-fast").returncode == 0
    with virtual_bus() as port:
        piped = replay("--port", port, "--allow-fast", stdin="y\n")
        assert piped.returncode == 1 and "no terminal to confirm on: pass --yes" in piped.stderr
        assert torque_enable(port) == ALL_OFF


def test_a_run_whose_terminal_closed_ramps_out_and_exits_129(tmp_path):
    """The live display writes to the terminal every few ticks; once the terminal is gone every
    write fails with EIO. After the hang-up the run still ramps to neutral, turns torque off and
    exits 129 (a display write once aborted the ramp out, and the exit was 1)."""
    with virtual_bus() as port:
        master, slave = os.openpty()
        proc = subprocess.Popen([sys.executable, "-m", "gaitrun", QUICK, "--D", "0.5", "--phi", "0.3", "--cycles", "20",
                                 "--rate", "50", "--port", port, "--log-dir", str(tmp_path), "--yes"],
                                stdin=subprocess.DEVNULL, stdout=slave, stderr=slave)
        os.close(slave)
        seen = b""
        while not GAIT_DRAWN.search(seen):  # the live display is drawing the gait stage, past its start
            try:  # (it redraws every 0.25 s: "cycle 0.1", 0.2 s of a 0.5 Hz gait, can be passed over)
                chunk = os.read(master, 4096)
            except OSError:  # EIO: the process closed the terminal, i.e. ended
                chunk = b""
            assert chunk, seen.decode("utf-8", "replace")[-2000:]
            seen += chunk
        os.close(master)
        proc.send_signal(signal.SIGHUP)
        assert proc.wait(timeout=TIMEOUT) == 129
        run = Runner.__new__(Runner)  # the run folder of this process, read as the fault suite reads one
        run.log_dir = tmp_path
        meta, events = check_logs(run)
        assert meta["stop_reason"] == "interrupted" and meta["signal"] == "SIGHUP"
        assert "ramp_out" in [e["message"] for e in events if e["kind"] == "stage"]
        assert torque_enable(port) == ALL_OFF
