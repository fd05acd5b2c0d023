"""Shared test set-up: per-user state (calibrations, set-up progress) in a fresh folder per test,
never the developer's ~/.config/gaitrun; runs on a simulated clock (:func:`simulated_runs`,
tests/simulated.py); reply timeouts on an in-process virtual bus as events of the emulator, not
wall-clock limits (:func:`_timeouts_on_the_emulators_events`); a short reply timeout
(:func:`short_reply_timeout`: with event timeouts it only shortens the wall-clock limit after
which a starved emulator is waited for).

The suite runs in parallel (pytest-xdist, addopts in pyproject.toml): every test writes under its
own tmp_path, opens its own pty and keeps per-user state in its own XDG_CONFIG_HOME.

A test waits on the wall clock only where real time is what it is about:

- processes and signals: tests/test_fault_suite.py and tests/test_bench_endings.py (each ending
  of a real ``gaitrun`` process beside a ``gaitrun virtual-bus`` process, signals sent on the
  command's own events; their gaits run tests/quick_robot.py's files, whose ramps are as short
  as the ramps' speed limit allows), test_bad_input's IN_A_PROCESS cases, Ctrl-C during ``map``
  and plotting without matplotlib, test_bus's bad-port scan, test_virtual_bus's ``virtual-bus``
  command: a reply from another process has no event to wait for, so those reads ask again;
- a live display on a real terminal: test_display's pty tests (redraws, the scan's progress bar);
- the wall-clock time stamps of a run: test_runner's t0_utc test (campaigns run on the simulated
  clock, whose runs' t0_utc moves with it, so their trials lie seconds apart as on the bench);
- the virtual servos' motion and faults, simulated on the wall clock: test_replay_plot's recording
  (servos following the commands in time), the fault suite's ``--unplug-after``, ``--lose`` and
  ``--hardware-error`` (timed faults, until the virtual bus's event triggers), test_bus's and
  test_virtual_bus's motion and its fault timed in seconds (the seconds trigger itself,
  raw_sdk.before_a_timed_fault), test_virtual_firmware (in-process runs put faults on the simulated
  clock's time line instead: ``call_at``);
- the scheduler's own timing is tested on a SimulatedClock (test_scheduler), never on the wall clock.
"""

from __future__ import annotations

import compileall
import contextlib
import gc
import os
import select
import stat
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest
import raw_sdk
import serial
from dynamixel_sdk import PortHandler
from simulated import runs_on_a_simulated_clock

from gaitrun.cli import one_blas_thread
from gaitrun.driver import sdk_link
from gaitrun.driver.virtual import VirtualBus
from gaitrun.runner.scheduler import SimulatedClock


@pytest.fixture(autouse=True)
def _private_config_home(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.mktemp("config")))


@pytest.fixture(autouse=True)
def _the_sessions_objects_frozen():
    """Each test starts with the objects its worker already holds frozen (gc.freeze: moved out of
    the collector's reach, in constant time), as a gaitrun process holds few. A run collects its
    set-up's garbage before torque on, then freezes what is left and unfreezes it at its end
    (runner/experiment.py); in a worker that full collection walked every module, test item and
    figure of the session, 0.15 s a run and 11 s of CPU over the suite, for a heap no gaitrun
    process has. What a test leaves frozen is collected after the next run's unfreeze (a worker
    peaks ~80 MB higher: benchmarks/README.md). Unfreezing after each test and collecting there
    cost more CPU than it saved."""
    gc.freeze()


CROSS_PROCESS_PTY_LATENCY_MS = f"{raw_sdk.LATENCY_MS:g}"  # the reply latency a gaitrun process allows its virtual bus


@pytest.fixture(autouse=True, scope="session")
def _patient_processes():
    """A `gaitrun` process a test starts reads a `gaitrun virtual-bus` in another process: no event
    says its replies are on the way (in this process `_timeouts_on_the_emulators_events` waits for
    them), so it allows 150 ms of latency (GAITRUN_PTY_LATENCY_MS) instead of 50 for a busy machine
    starving that process. A servo that is gone still times out (each reply wait ~0.3 s), and scans
    cap the latency as they do for users. For the whole session, so module fixtures' runs have it too."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(sdk_link.PTY_LATENCY_ENV, CROSS_PROCESS_PTY_LATENCY_MS)
        yield


PACKAGES = ("gaitrun", "driver", "gaits", "runner", "tracking", "robots")  # the folders gaitrun.* is installed from


def pytest_configure(config):
    """Where PYTHONDONTWRITEBYTECODE is set (this project's shared machine sets it), every process of
    the session (5 test workers, ~200 gaitrun processes the tests start) would compile each gaitrun
    module it imports afresh: ~4 s of CPU per worker's collection, ~0.13 s per gaitrun process. The
    session keeps byte code as Python does by default (``__pycache__`` beside the sources, ignored
    by git): gaitrun is compiled once before the workers start, and every later process reads it.
    (A PYTHONPYCACHEPREFIX folder instead was slower: every process then compiles the standard
    library and numpy afresh there, as their own byte code is looked for in that folder only.)
    First, numpy's BLAS gets one thread in every process of the session, as in a command's
    (gaitrun/cli.py, :func:`one_blas_thread`): 5 workers on 2 cores each spun a second thread."""
    one_blas_thread()  # the workers (started after this) load numpy as a command's process does
    if not os.environ.get("PYTHONDONTWRITEBYTECODE") or os.environ.get("PYTEST_XDIST_WORKER"):
        return  # byte code is kept already, or this is a worker of a session that set it up
    del os.environ["PYTHONDONTWRITEBYTECODE"]
    sys.dont_write_bytecode = False
    root = Path(__file__).resolve().parents[1]
    for folder in (*PACKAGES, "tests"):
        compileall.compile_dir(root / folder, quiet=1, workers=os.cpu_count() or 1)
    _rewrite_the_test_modules_once(config, root / "tests")


def _rewrite_the_test_modules_once(config, tests: Path) -> None:
    """Each worker imports every test module to collect the suite, and pytest rewrites a test
    module's asserts on import (~2 s of CPU for this suite's ~60 modules) unless its rewritten byte
    code is cached (tests/__pycache__/*-pytest-*.pyc). In a fresh clone, as in CI, the 5 workers
    would each rewrite them all at once; here they are rewritten once, 2 at a time, as pytest's own
    import hook does (its functions; if a pytest release renames them, the workers do it as before)."""
    try:
        from _pytest.assertion import rewrite

        state = config.stash[rewrite.assertstate_key]
        pending = []
        for fn in sorted(tests.glob("test_*.py")) + [tests / "conftest.py"]:
            pyc = rewrite.get_cache_dir(fn) / (fn.name[:-3] + rewrite.PYC_TAIL)
            if rewrite.try_makedirs(pyc.parent) and rewrite._read_pyc(fn, pyc, state.trace) is None:
                pending.append((fn, pyc))
    except (ImportError, AttributeError, KeyError):
        return

    def rewrite_all(jobs) -> None:
        for fn, pyc in jobs:
            try:
                source_hash, code = rewrite._rewrite_test(fn, config)
            except SyntaxError:
                continue  # collecting it reports the error, as it would without this
            rewrite._write_pyc(state, code, source_hash, pyc)

    halves = [pending[0::2], pending[1::2]]
    child = os.fork() if len(pending) > 1 and (os.cpu_count() or 1) > 1 else -1
    if child == 0:  # the second half, in a forked copy of this process (no thread runs yet)
        try:
            rewrite_all(halves[1])
        finally:
            os._exit(0)
    rewrite_all(halves[0] if child > 0 else pending)
    if child > 0:
        os.waitpid(child, 0)


WAITING_MODULES = ("test_fault_suite.py", "test_bench_endings.py", "test_mocap.py", "test_port_stall.py")
"""Their tests mostly wait on real processes in real time (5-23 s each, ~1-2 s of CPU)."""
WAITING_SPREAD = 0.7  # the share of a worker's run its waiting tests are spread over
# The workers whose runs hold them: more at once (each a gaitrun process and a virtual-bus process
# answering it in real time) left replies later than the processes allow beside two busy loops
# (5 failures in 2 suite runs of 3 with all 5 workers sharing them, against 1 in 12 with ~2).
WAITING_WORKERS = 3


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist's worksteal, worker k starts with the k-th of n equal runs of the
    collection, and an idle worker later steals the last half of the longest queue (by count). In
    collection order the waiting modules' ~80 long tests fill one or two runs: their worker finishes
    seconds after the rest. So the runs of WAITING_WORKERS workers get an equal share of them,
    spread over their first WAITING_SPREAD between the other tests (kept in their order: module
    fixtures stay on few workers), the tests marked ``long`` first (one started late would end
    late); the other workers' runs, and the short tests at the end, are what the idle steal.
    Every worker collects this same order."""
    workers = getattr(config, "workerinput", {}).get("workercount", 0)
    if workers < 2:
        return
    long = [i for i in items if i.get_closest_marker("long")]
    waiting = long + [i for i in items if i.path.name in WAITING_MODULES and i not in long]
    others = [i for i in items if i not in waiting]
    ordered, pending = [], len(items)
    sharing = min(workers, WAITING_WORKERS)
    for k in range(workers):  # the runs xdist sends: len(pending) // workers_remaining, in turn
        size = pending // (workers - k)
        mine = waiting[k::sharing] if k < sharing else []
        run = others[:max(0, size - len(mine))]
        del others[:len(run)]
        every = WAITING_SPREAD * len(run) / max(1, len(mine))  # others between two waiting tests
        for j, item in enumerate(mine):
            run.insert(round(j * every) + j, item)
        ordered += run
        pending -= size
    items[:] = ordered + others

EMULATOR_BUSY_LIMIT_S = 10.0  # an emulator (or pty worker) still busy after this long is stuck, not starved
SETTLED_CHECK_S = 0.0005  # one look at whether the emulator is busy (VirtualBus.drain's own poll)


@pytest.fixture(autouse=True, scope="session")
def _timeouts_on_the_emulators_events():
    """On a pty served by a VirtualBus in this process a reply timeout is an event, not a
    wall-clock limit: the SDK's wait for a reply ends with COMM_RX_TIMEOUT (through the SDK's own
    code) once the emulator has taken in every byte the host wrote (its ``bytes_in``), answered
    (``VirtualBus.drain``: nothing waiting, not busy) and every byte it wrote has reached the
    host's side of the pty (its ``bytes_out`` against what the host's serial ports read or
    discarded: the kernel moves pty bytes in a worker a loaded machine also starves), with no
    reply byte left to read. So a servo that does not answer (silent, gone, unplugged, a dropped
    packet) times out as soon as that is certain, and a starved emulator thread is waited for
    (up to EMULATOR_BUSY_LIMIT_S) rather than read as a silent servo. Every PortHandler (the raw
    SDK's, PatientPort, gaitrun's ReplyPort) is covered; other ports keep the SDK's rule. The
    torque-off's wait for a quiet line (``ReplyPort.discard_late_replies``) ends on the same event. Replies
    late on purpose (``Faults.latency_ms``) are waited for too: no in-process test is about a
    reply later than the SDK's limit (the late-reply test leaves one in flight with ``readTx``).
    For the whole session: a module fixture's run (test_figures' dry run, test_replay_plot's
    recording) is set up before any function-scoped fixture, and under load it read the SDK's
    wall-clock limit as four lost readback reads ("servo lost") in 1 busy-loop suite run of 6."""
    serving: dict[str, VirtualBus] = {}
    sent: dict[str, int] = {}  # bytes the host wrote to each pty (any os.write on it: pyserial's, GoalWriter's)
    by_device: dict[int, str] = {}  # the ptys by device number
    received: dict[str, int] = {}  # bytes they took from it (read or discarded)
    start, stop = VirtualBus.start, VirtualBus.stop
    read, reset, os_write = serial.Serial.read, serial.Serial.reset_input_buffer, os.write

    def started(self):
        out = start(self)
        serving[self.port] = self
        sent[self.port] = received[self.port] = 0
        by_device[os.stat(self.port).st_rdev] = self.port
        return out

    def stopped(self):
        serving.pop(self.port, None)
        for device in [d for d, name in by_device.items() if name == self.port]:
            del by_device[device]
        stop(self)

    def counted_write(fd, data):
        n = os_write(fd, data)
        if by_device:
            with contextlib.suppress(OSError):
                st = os.fstat(fd)
                name = by_device.get(st.st_rdev) if stat.S_ISCHR(st.st_mode) else None
                if name is not None:
                    sent[name] += n
        return n

    def counted_read(ser, size=1):
        data = read(ser, size)
        if ser.port in received:
            received[ser.port] += len(data)
        return data

    def counted_reset(ser):
        if ser.port in received and ser.is_open:
            received[ser.port] += ser.in_waiting
        reset(ser)

    def delivered(port, vb: VirtualBus) -> bool:
        return received[vb.port] + port.ser.in_waiting >= vb.stats["bytes_out"]

    def settled(port, vb: VirtualBus) -> bool:
        """The emulator has everything the host sent and has answered it all, and the answers are
        here; or the adapter is unplugged (nothing more comes)."""
        if vb.unplugged.is_set():
            return True
        return vb.stats["bytes_in"] >= sent[vb.port] and vb.drain(timeout=SETTLED_CHECK_S) and delivered(port, vb)

    def until_settled(port, vb: VirtualBus) -> None:
        """Wait (up to EMULATOR_BUSY_LIMIT_S) until the emulator, and the kernel's pty worker both
        ways, got the CPU and :func:`settled` holds."""
        deadline = time.monotonic() + EMULATOR_BUSY_LIMIT_S
        while not settled(port, vb) and time.monotonic() < deadline:
            select.select([port.ser.fileno()], [], [], 0.01)

    def in_transit(port, vb: VirtualBus) -> bool:
        """After the wall-clock limit: whether a reply turned up once the emulator got the CPU."""
        until_settled(port, vb)
        return port.ser.in_waiting > 0

    def is_packet_timeout(port) -> bool:
        expired = port.getTimeSinceStart() > port.packet_timeout
        vb = serving.get(port.port_name)
        if vb is not None and port.ser is not None and port.ser.is_open:
            if not expired and not (settled(port, vb) and not port.ser.in_waiting):
                return False
            if expired and in_transit(port, vb):
                return False  # the reply came once the emulator (and the kernel) got the CPU: the SDK reads it
        elif not expired:
            return False
        port.packet_timeout = 0  # as the SDK's own isPacketTimeout
        return True

    def discard_late_replies(port, max_s: float = 0.5) -> int:
        """The quiet line the torque-off waits for before its read-back, as an event too: once the
        emulator has answered everything (late replies included) and its answers are here, what is
        waiting is dropped; until nothing more comes. (The wall-clock rule waits one reply timeout,
        0.3 s at the tests' 150 ms latency, at the end of every run.)"""
        vb = serving.get(port.port_name)
        if vb is None or port.ser is None or not port.ser.is_open:
            return discard(port, max_s)
        dropped = 0
        while True:
            until_settled(port, vb)
            waiting = port.ser.in_waiting
            if not waiting:
                return dropped
            dropped += len(port.ser.read(waiting))

    discard = sdk_link.ReplyPort.discard_late_replies
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sdk_link.ReplyPort, "discard_late_replies", discard_late_replies)
        patch.setattr(VirtualBus, "start", started)
        patch.setattr(VirtualBus, "stop", stopped)
        patch.setattr(serial.Serial, "read", counted_read)
        patch.setattr(os, "write", counted_write)
        patch.setattr(serial.Serial, "reset_input_buffer", counted_reset)
        patch.setattr(PortHandler, "isPacketTimeout", is_packet_timeout)
        yield


@pytest.fixture
def simulated_runs() -> Iterator[SimulatedClock]:
    """The test's runs on a simulated clock (:func:`runs_on_a_simulated_clock`); the clock, for
    ``call_at`` (a fault or a signal at a time of the run)."""
    with runs_on_a_simulated_clock() as clock:
        yield clock


SHORT_PTY_LATENCY_MS = 25.0  # reply timeout 52 ms (not 102): still ~80 x the in-process emulator's median reply


@pytest.fixture
def short_reply_timeout(monkeypatch) -> float:
    """Every Bus opened on a pty in the test allows SHORT_PTY_LATENCY_MS of reply latency instead
    of the 50 ms meant for a `gaitrun virtual-bus` process on a loaded machine: for tests of silent
    servos with the virtual bus in this process, where each silent reply costs a whole timeout
    (retried up to 8 times in set-up). Not for tests that need every other reply in time without
    retries (a scan, streaming reads) or whose seeded drops a late reply would shift."""
    monkeypatch.setattr(sdk_link, "PTY_LATENCY_MS", SHORT_PTY_LATENCY_MS)
    monkeypatch.delenv(sdk_link.PTY_LATENCY_ENV, raising=False)
    return SHORT_PTY_LATENCY_MS
