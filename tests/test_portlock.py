"""One user per port: the flock taken by Bus.open, seen from two processes on one virtual bus."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import textwrap

import pytest
import serial

from gaitrun.driver.bus import Bus
from gaitrun.driver.bus_errors import PortBusy
from gaitrun.driver.portlock import PortLock, holder_pid
from gaitrun.driver.virtual import VirtualBus

SERVOS = [(1, "XL-320"), (2, "AX-12A")]

HOLDER = textwrap.dedent("""
    import sys
    from gaitrun.driver.bus import Bus
    bus = Bus(sys.argv[1], [(1, "XL-320"), (2, "AX-12A")]).open()
    bus.verify()
    print("holding", flush=True)
    sys.stdin.readline()  # hold the port until the test says so
    bus.close()
""")


@pytest.fixture()
def held():
    """A virtual bus and another process holding its port through a Bus."""
    with VirtualBus(SERVOS) as vb:
        proc = subprocess.Popen([sys.executable, "-c", HOLDER, vb.port], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "holding"
            yield vb, proc
        finally:
            if proc.poll() is None:
                proc.stdin.write("\n")
                proc.stdin.flush()
            proc.wait(timeout=10)
            proc.stdin.close()  # its pipes, or a later gc.collect reports them as unclosed files
            proc.stdout.close()


def test_second_process_is_refused_naming_the_holder(held):
    vb, proc = held
    with pytest.raises(PortBusy) as info:
        Bus(vb.port, SERVOS).open()
    assert info.value.pid == proc.pid
    assert f"process {proc.pid}" in str(info.value) and vb.port in str(info.value)
    # nothing was sent: the holder's servos saw no packet from the refused bus
    packets = vb.stats["packets"]
    with pytest.raises(PortBusy):
        Bus(vb.port, SERVOS).open()
    assert vb.stats["packets"] == packets


def test_port_free_again_when_the_holder_closes(held):
    vb, proc = held
    proc.stdin.write("\n")
    proc.stdin.flush()
    assert proc.wait(timeout=10) == 0
    with Bus(vb.port, SERVOS) as bus:
        bus.verify()


def test_lock_dies_with_a_killed_holder(held):
    vb, proc = held
    proc.kill()  # SIGKILL: the kernel drops the flock with the process
    proc.wait(timeout=10)
    with Bus(vb.port, SERVOS) as bus:
        bus.verify()


def test_scan_and_run_refused_through_the_cli(held, tmp_path):
    vb, proc = held
    for cmd in (["scan", "--port", vb.port, "--ids", "1-2"],
                ["quadruped", "--D", "0.5", "--phi", "0.3", "--port", vb.port, "--yes", "--quiet",
                 "--log-dir", str(tmp_path)]):
        out = subprocess.run([sys.executable, "-m", "gaitrun", *cmd], capture_output=True, text=True, timeout=60)
        assert out.returncode != 0
        assert "Traceback" not in out.stderr
        assert f"in use by process {proc.pid}" in out.stderr, out.stderr


def test_pyserial_exclusive_and_gaitrun_refuse_each_other():
    with VirtualBus(SERVOS) as vb:
        ser = serial.Serial(vb.port, exclusive=True)
        try:
            with pytest.raises(PortBusy) as info:
                Bus(vb.port, SERVOS).open()
            assert info.value.pid == os.getpid()
        finally:
            ser.close()
        with Bus(vb.port, SERVOS):
            with pytest.raises(serial.SerialException, match="exclusively lock"):
                serial.Serial(vb.port, exclusive=True)


def test_same_process_second_bus_refused_and_lock_released_on_failed_open():
    with VirtualBus(SERVOS) as vb:
        with Bus(vb.port, SERVOS):
            with pytest.raises(PortBusy, match="this process"):
                Bus(vb.port, SERVOS).open()
        bad = Bus(vb.port, SERVOS, baud=123)  # open fails after the lock: the lock must not stay behind
        with pytest.raises(Exception, match="baud"):
            bad.open()
        with PortLock(vb.port) as lock:
            assert lock.held


def test_holder_pid_reads_proc_locks_format(tmp_path):
    target = tmp_path / "dev"
    target.write_text("")
    st = os.stat(target)
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    locks = tmp_path / "locks"
    locks.write_text(f"1: POSIX  ADVISORY  WRITE 11 {key} 0 EOF\n"
                     f"2: FLOCK  ADVISORY  WRITE 4242 {key} 0 EOF\n"
                     f"2: -> FLOCK  ADVISORY  WRITE 77 {key} 0 EOF\n")
    assert holder_pid(str(target), str(locks)) == 4242
    locks.write_text("1: FLOCK  ADVISORY  WRITE 4242 00:01:1 0 EOF\n")
    assert holder_pid(str(target), str(locks)) is None
    with open(target) as f:  # the real /proc/locks names this process
        fcntl.flock(f, fcntl.LOCK_EX)
        assert holder_pid(str(target)) == os.getpid()
