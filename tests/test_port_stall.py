"""A port whose reader stalls mid-stream (a hung adapter): the runner sleeps, never spins, and the run
still ends safely.

The virtual bus runs in its own process (``gaitrun virtual-bus quadruped --stall-reading WHEN
--stall-for S``): 50 goal positions after torque-on (an event, the same on any machine) it stops
reading the pty, says ``stalled: ...`` on stdout, and ``reading the port again: N bytes waiting``
S seconds later (N: the pty's fill, read by the virtual bus, not the runner). The runner is a real
``gaitrun`` subprocess; its CPU time over the stall is read from /proc/PID/stat. Before the fix the
goal write fell back to pyserial's ``write``, which retries EAGAIN at once: a spin (0.47 s of CPU over
a 2 s stall with the load average at 8, against 0.09 s after it).
"""

from __future__ import annotations

import os
import select
import subprocess
import time

import pytest
from test_fault_suite import JOINTS, TIMEOUT, Runner, check_logs, torque_enable, virtual_bus_process

STALL_S = 2.0  # the span the runner must sleep through: real time is what this test is about
PTY_FULL_BYTES = 4000  # FIONREAD counts the line discipline's buffer: 4095 bytes once full (the rest waits behind it)


def stalling_bus(*stall: str):
    """``gaitrun virtual-bus quadruped --stall-reading torque-on+50 STALL…``; yields (port, its process)."""
    return virtual_bus_process("--stall-reading", "torque-on+50", *stall, stderr=subprocess.DEVNULL)


def next_line(proc: subprocess.Popen, timeout: float = TIMEOUT) -> str:
    """The virtual bus's next stdout line (an event it reports), waited for in select."""
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    assert ready, f"no line from the virtual bus within {timeout} s"
    return proc.stdout.readline().strip()


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (/proc/PID/stat, fields 14 and 15)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_runner_sleeps_while_the_port_is_full_and_ends_with_torque_off(tmp_path):
    with stalling_bus("--stall-for", str(STALL_S)) as (port, bus):
        run = Runner(port, tmp_path, "--cycles", "1", "--rate", "1000")
        assert next_line(bus).startswith("stalled:")
        t0, cpu0 = time.monotonic(), cpu_s(run.proc.pid)
        resumed = next_line(bus)
        wall, cpu = time.monotonic() - t0, cpu_s(run.proc.pid) - cpu0
        assert resumed.startswith("reading the port again")
        waiting = int(resumed.split(": ")[1].split()[0])
        assert waiting >= PTY_FULL_BYTES, f"the runner never filled the port ({waiting} bytes waiting)"
        # ~0.05-0.1 of the stall while it fills the pty at 1000 Hz and then sleeps in poll; a spin is ~all of it
        print(f"runner CPU {cpu:.2f} s over a {wall:.2f} s stall; load {os.getloadavg()[0]:.1f}")
        assert cpu < 0.15 * wall, f"runner used {cpu:.2f} s of CPU over a {wall:.2f} s stall"
        code, _, err = run.finish()
        assert code == 0, err
        meta, events = check_logs(run)
        assert meta["stop_reason"] == "completed"
        assert meta["write_stalls"]["waited"] >= 1  # it said it waited for the port
        off = [e for e in events if e["kind"] == "torque_off"]
        assert off and off[-1]["confirmed"] == [i for i, _, _ in JOINTS]
        assert torque_enable(port) == {i: 0 for i, _, _ in JOINTS}  # read back with the raw SDK


@pytest.mark.long
def test_a_port_that_never_drains_ends_with_the_stated_error(tmp_path):
    """The reader never resumes: the run stops with a one-line error naming the stall and says the
    torque-off could not be confirmed (nothing can reach the servos), exit 1, never a claim of torque off."""
    with stalling_bus() as (port, bus):
        run = Runner(port, tmp_path, "--cycles", "1", "--rate", "1000")
        assert next_line(bus).startswith("stalled:")
        code, out, err = run.finish()
        assert code == 1, err
        meta, events = check_logs(run)
        assert "stopped reading" in meta["stop_reason"] and "Traceback" not in err
        assert "torque_off" not in [e["kind"] for e in events]
        assert "torque_off_unconfirmed" in [e["kind"] for e in events]
        assert "may still hold torque" in err + out
