"""One experiment on the bench: verify, ramp in, stream N gait cycles, ramp out, torque off.

Every exit path (completion, Ctrl-C, SIGTERM / SIGHUP / SIGQUIT, servo fault, a servo lost,
unplugged adapter, any exception) ends with a torque-off verified per servo (what could not be
confirmed is named, and the exit is non-zero) and a complete run log on disk. Only SIGKILL
cannot be handled. The phases decide what a signal does:

- setup (open, verify, configure, the prompt): abort at once; torque was never enabled.
- the torque-on write: signals wait until it is on the wire and read back (``torque_on_requested``
  is logged before it), then count as arriving while streaming.
- streaming: the first signal ramps to neutral, a second turns torque off at once.
- closing (the torque-off): signals are logged and otherwise ignored until it is done.
After SIGHUP the terminal is gone: output goes to /dev/null and cannot change the ending.

This module is the sequencing; ticks.csv is written by :mod:`gaitrun.runner.tick_recorder`, readback
and health polling between ticks (and a servo lost while streaming) are :mod:`gaitrun.runner.slack_poller`'s.
"""

from __future__ import annotations

import bisect
import contextlib
import gc
import math
import platform
import signal
import time
import traceback
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
from rich.console import Console
from rich.markup import escape

from gaitrun.driver.bus import Bus
from gaitrun.driver.bus_errors import (
    AdapterUnplugged,
    CorruptReply,
    PortError,
    ServoHardwareError,
    ServoTimeout,
    holding_torque,
    releasing,
    servo_name,
    servo_names,
)
from gaitrun.driver.discovery import Found
from gaitrun.driver.protocol import Protocol
from gaitrun.errors import GaitrunError
from gaitrun.gaits import Gait
from gaitrun.messages import warning
from gaitrun.robots import Robot
from gaitrun.runner.display import RunDisplay
from gaitrun.runner.preflight import check_gait, check_rates, health_fits, health_shortfall, stability_warning
from gaitrun.runner.ramp import ramp_duration, ramp_pose
from gaitrun.runner.runlog import RunLog
from gaitrun.runner.scheduler import Scheduler, StopStreaming
from gaitrun.runner.slack_poller import ServoLost, SlackPoller
from gaitrun.runner.tick_recorder import BATCH, TickRecorder
from gaitrun.stop_signals import STOP_SIGNALS, exit_code, held, silence_hung_up_terminal

if TYPE_CHECKING:  # a run loads motion capture only with --mocap (gaitrun.commands.virtual_mocap)
    from gaitrun.runner.mocap_recorder import MocapRecorder

TWO_PI = 2 * math.pi
# Attempts after a lost or corrupt reply while verifying and configuring (not timed): at 30 % lost
# replies (`--drop-rate 0.3`) a read still fails once in ~50 000, so set-up survives what streaming rehearses.
SETUP_RETRIES = 8
START_LIMIT_TOLERANCE_DEG = 3.0  # a start pose further outside a joint's limits is refused


class HardStop(BaseException):
    """Second interrupt while streaming: skip the ramp, torque off at once."""


class Interrupted(BaseException):
    """A stop signal before torque on: abort at once."""


@dataclass
class RunOptions:
    cycles: int = 5
    rate_hz: float = 100.0
    readback_hz: float = 0.0
    health_hz: float = 1.0
    log_dir: Path = Path("runs")
    port: str | None = None
    dry_run: bool = False
    yes: bool = False
    quiet: bool = False
    max_speed_dps: float = 60.0  # peak joint speed of the ramps
    ramp_in_min_s: float | None = None  # shortest ramp in (None: the robot file's gait.ramp_in_min_s)
    ramp_out_min_s: float | None = None  # shortest ramp to neutral, completed or interrupted (None: the file's)
    realtime: dict | None = None  # what --realtime applied (driver.realtime), for the run log
    allow_fast: bool = False  # skip the speed / setpoints-per-cycle refusal (preflight.check_gait)


@dataclass
class RunResult:
    log_path: Path | None  # None: the port never opened, so no run folder was made
    stop_reason: str
    exit_code: int
    stats: dict = field(default_factory=dict)
    unconfirmed: dict[int, str] = field(default_factory=dict)  # servos whose torque-off was not confirmed
    readback_reads: int = 0
    readback_asked: float = 0.0
    warnings: list[str] = field(default_factory=list)


def neutral_pose(robot: Robot) -> np.ndarray:
    """Every joint at 0 deg (feet down, straight back), clipped into its limits."""
    return np.array([min(max(0.0, j.limits_deg[0]), j.limits_deg[1]) for j in robot.joints])


def servos_not_in(bus: Bus, ids: list[int], robot: Robot) -> tuple[list[Found], bool]:
    """(servos answering on ``bus`` whose IDs are not ``ids``, whether Protocol 1.0 replies came
    garbled). Protocol 2.0 by one broadcast PING (~0.8 s: the SDK waits every reply slot), 1.0 by a
    broadcast PING too; a robot with 1.0 servos of its own garbles that one (1.0 has no reply slots),
    so its garbling is not counted."""
    mine = set(ids)
    others = [f for f in bus.scan([i for i in range(253) if i not in mine], (Protocol.V2,)) if f.id not in mine]
    heard, garbled = bus.broadcast_ping1()
    for i in heard:
        if i in mine:
            continue
        try:
            others.append(Found(i, Protocol.V1, bus.ping(i, Protocol.V1, retries=1)))
        except (ServoTimeout, CorruptReply):
            continue
    own_v1 = any(j.servo.protocol == Protocol.V1 for j in robot.joints)
    return sorted(others, key=lambda f: f.id), garbled and not own_v1


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("gaitrun", "dynamixel-sdk", "numpy", "pyserial", "scipy", "rich"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[dist] = metadata.version(dist)
    return out


class Experiment:
    """Runs one gait on one robot over an open port; see :meth:`run`."""

    def __init__(self, robot: Robot, gait: Gait, options: RunOptions, console: Console,
                 confirm: Callable[[str], bool] | None = None, clock: Callable[[], float] = time.monotonic,
                 mocap: MocapRecorder | None = None, said: set[str] | None = None,
                 sleep: Callable[[float], None] = time.sleep, wall_clock: Callable[[], float] = time.time):
        self.robot, self.gait, self.opt, self.console = robot, gait, options, console
        self.mocap = mocap  # live motion capture: connected before torque on, closed after the torque-off
        self.said = set() if said is None else said  # warnings on screen already (a campaign's earlier trials)
        self.confirm = confirm
        self.clock, self.sleep = clock, sleep  # every stage's timing (a SimulatedClock's pair waits for nothing)
        self.wall_clock = wall_clock  # the run's absolute time base, t0_utc (moves with ``clock`` when simulated)
        self.ids = [j.id for j in robot.joints]
        self._names = {j.id: j.name for j in robot.joints}
        self.lo = np.array([j.limits_deg[0] for j in robot.joints])
        self.hi = np.array([j.limits_deg[1] for j in robot.joints])
        self.interrupts = 0
        self.stop_signal: str | None = None  # the first stop signal's name
        self.phase = "setup"  # setup -> streaming -> closing (what a signal does, see the module docstring)
        self._stream_t0: float | None = None  # clock at torque on (readback asked counts from here)
        self._stack = contextlib.ExitStack()
        self.bus_errors = 0
        self.scheduler = Scheduler(options.rate_hz, clock=clock, sleep=sleep)
        self.display = RunDisplay(console, options.cycles, enabled=not options.quiet, clock=clock)
        self.display.motion = mocap  # its live motion, read by the display (never waited for)
        self.log: RunLog | None = None
        self._current = neutral_pose(robot)  # last pose a ramp commanded (None: the gait's at _last_phase)
        self.table = None  # the gait stage's CycleTable (None: the stage's _gait_tick needs none, as replay's)
        self.t_gait0: float | None = None
        self.writer: Callable[[np.ndarray], bool] | None = None  # set once torque is on
        self.recorder: TickRecorder | None = None  # ticks.csv, opened once torque is on
        self.poller: SlackPoller | None = None  # readback and health between ticks (set in run)
        self._last_phase = 0.0
        self._ticks_before_gait = 0
        self._display_every = max(1, int(options.rate_hz // 25))  # gait ticks between display updates
        self._display_t: float | None = None  # the gait tick whose display update waits for the slack
        self._last_gait_t: float | None = None  # the gait's last tick (its figures show with the next stage)

    @property
    def current(self):
        """The last commanded pose (deg): a ramp's last, or the gait's at its last tick's phase."""
        return self._current if self._current is not None else self.table.setpoint(self._last_phase)[0]

    @current.setter
    def current(self, angles) -> None:
        self._current = angles

    # -- signals -------------------------------------------------------------------------
    def _on_signal(self, signum, _frame) -> None:
        name = signal.Signals(signum).name
        if signum == signal.SIGHUP:
            silence_hung_up_terminal()
        self.interrupts += 1
        self.stop_signal = self.stop_signal or name
        if self.log is not None and not self.log.closed:  # a signal while meta.json is written: nothing to add
            self.log.event("signal", name, count=self.interrupts, phase=self.phase)
        if self.phase == "closing":
            return  # the torque-off runs to its end
        if self.phase == "setup":
            raise Interrupted(name)
        if self.interrupts >= 2:
            raise HardStop

    @property
    def _interrupt_code(self) -> int:
        """128 + the first stop signal's number (SIGINT 130, SIGTERM 143, SIGHUP 129, SIGQUIT 131)."""
        return exit_code(self.stop_signal)

    @contextlib.contextmanager
    def _signals(self):
        old = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    # -- meta ----------------------------------------------------------------------------
    def _meta(self, port: str) -> dict:
        return {
            "robot": self.robot.name, "robot_file": str(self.robot.path), "robot_sha256": self.robot.sha256,
            "gait": self.gait.describe(), "rate_hz": self.opt.rate_hz, "cycles": self.opt.cycles,
            "readback_hz": self.opt.readback_hz, "port": port, "dry_run": self.opt.dry_run,
            "joints": list(self.gait.joint_names), "versions": _versions(),
            "calibration": str(self.robot.calibration) if self.robot.calibration else None,
            "calibration_sha256": self.robot.calibration_sha256, "realtime": self.opt.realtime,
        }

    # -- the run -------------------------------------------------------------------------
    def preflight(self, port: str) -> list[str]:
        """Refuse (preflight.RunRefused) what the hardware cannot do; the warnings to show."""
        if not self.opt.allow_fast:
            check_gait(self.gait, self.opt.rate_hz)
        warnings = self._wire_checks(port)
        warning = stability_warning(self.gait)
        return warnings + ([warning] if warning else [])

    def _wire_checks(self, port: str) -> list[str]:
        """check_rates (refusals) and the health budget (a warning, :func:`health_shortfall`); keeps the
        wire budget, whose read costs seed the slack poller's."""
        opt = self.opt
        self.budget = check_rates(self.robot, port, opt.rate_hz, opt.readback_hz)
        short = health_shortfall(self.robot, self.budget, opt.rate_hz, opt.readback_hz, opt.health_hz)
        return [short] if short else []

    def run(self, port: str) -> RunResult:
        """Everything from opening ``port`` to torque off; never leaves torque on unconfirmed."""
        early = self.preflight(port)  # before a run log or the port: a refusal changes nothing
        # the folder is made once the port has opened (_open_log): a wrong or busy port leaves nothing in runs/
        self.log = log = RunLog(self.opt.log_dir, self.robot.name, self._meta(port), create=False)
        for w in early:  # on screen before anything moves (and before the prompt); once per campaign
            if w not in self.said:
                with contextlib.suppress(OSError):
                    self.console.print(f"[yellow]warning:[/] {escape(w)}", highlight=False, soft_wrap=True)
                self.said.add(w)
            log.event("warning", w)
        warnings: list[str] = []  # the ones found at the end, for the report
        stop_reason, code = "completed", 0
        unconfirmed: dict[int, str] = {}
        self.bus = bus = Bus(port, self.robot)
        budget = self.budget  # no health reads while streaming where none fits (preflight warned)
        health_hz = self.opt.health_hz if health_fits(budget, self.opt.rate_hz) else 0.0
        self.poller = poller = SlackPoller(bus, self.robot, log, self.display.state, readback_hz=self.opt.readback_hz,
                                           health_hz=health_hz, clock=self.clock,
                                           read_cost_s=budget.read_s, health_cost_s=budget.health_s,
                                           streaming=lambda: self.phase == "streaming")
        with self._signals():
            try:
                try:
                    self._session(bus, log)
                    if self.interrupts:
                        stop_reason, code = "interrupted", self._interrupt_code
                except StopStreaming:
                    stop_reason, code = "interrupted", self._interrupt_code
                    self._ramp_out_after_interrupt(bus)
            except Interrupted:
                stop_reason, code = "interrupted", self._interrupt_code
                log.event("interrupted", "before torque on: torque was never enabled")
            except (HardStop, KeyboardInterrupt):
                stop_reason, code = "interrupted", self._interrupt_code
                log.event("hard_stop", "second interrupt: torque off at once")
            except ServoLost as err:
                stop_reason, code = f"error: {err}", 1
                log.event("fault", str(err), servo=err.servo)
            except ServoHardwareError as err:
                stop_reason, code = f"error: {err}", 1
                log.event("fault", str(err), servo=getattr(err, "servo", None))
            except (AdapterUnplugged, PortError) as err:
                stop_reason, code = f"error: {err}", 1
                log.event("port_error", str(err))
            except GaitrunError as err:
                stop_reason, code = f"error: {err}", err.exit_code
                log.event("error", str(err))
            except Exception as err:  # noqa: BLE001 - a run log must record every ending
                stop_reason, code = f"error: unexpected {type(err).__name__}: {err}", 1
                log.event("exception", str(err), traceback=traceback.format_exc())
            finally:
                self.phase = "closing"  # from here on signals cannot cut the torque-off short
                gc.unfreeze()
                if bus.is_open:  # a signal between the port's opening and the folder's: the log is still kept
                    self._open_log()
                display_bug = None
                try:
                    with contextlib.suppress(OSError):  # the terminal can be gone (output goes to /dev/null
                        self._stack.close()  # after a hang-up, stop_signals): the live display
                except Exception as err:  # noqa: BLE001 - a bug: logged, and raised after the torque-off
                    display_bug = err
                    if code == 0:
                        stop_reason, code = f"error: unexpected {type(err).__name__} in the display: {err}", 1
                    log.event("exception", str(err), traceback=traceback.format_exc())
                unconfirmed = self._torque_off(bus, log)
                self._write_pending_rows(log)
                mocap = self._close_mocap(log, warnings)
                if unconfirmed:
                    named = servo_names(unconfirmed, self.robot.servo_names)
                    if code == 0:
                        stop_reason, code = f"error: torque-off not confirmed on {named}", 1
                asked = self._readback_asked()
                if self.opt.readback_hz > 0 and poller.readback_reads < asked / 2:
                    w = (f"readback made {poller.readback_reads} reads of the ~{asked:.0f} asked "
                         f"(--readback {self.opt.readback_hz:g}): reads wait for slack between ticks")
                    warnings.append(w)
                    log.event("warning", w)
                rounds = self._health_asked()
                if poller.health_hz > 0 and poller.health_rounds < rounds / 2:
                    w = (f"health: {poller.health_rounds} rounds of every servo's health made of the ~{rounds:.0f} asked "
                         f"(--health {self.opt.health_hz:g}): reads wait for slack between ticks")
                    warnings.append(w)
                    log.event("warning", w)
                stats = self.scheduler.stats.summary()
                stalls = vars(self.writer.stalls) if self.writer is not None else {}
                log.close(stop_reason, ticks=stats, bus_errors=self.bus_errors, read_errors=poller.read_errors,
                          write_stalls=stalls,
                          reads_deferred=poller.reads_deferred, readback_reads=poller.readback_reads,
                          health_reads=poller.health_reads, health_rounds=poller.health_rounds,
                          readback_asked=round(asked, 1), signal=self.stop_signal,
                          torque_unconfirmed={str(k): v for k, v in unconfirmed.items()},
                          phase_error_ticks=self._phase_error_ticks(), **mocap)
                if display_bug is not None:
                    raise display_bug
        return RunResult(log.path, stop_reason, code, stats, unconfirmed, poller.readback_reads, asked, warnings)

    def _close_mocap(self, log: RunLog, warnings: list[str]) -> dict:
        """Stop the motion capture: its meta.json entry; its notes are the report's (never an error)."""
        if self.mocap is None:
            return {}
        try:
            meta, notes = self.mocap.close(self.clock())
        except Exception as err:  # noqa: BLE001 - the run log must still close
            meta, notes = {"error": str(err)}, [f"motion capture: not closed cleanly: {err}"]
        for n in notes:
            warnings.append(n)
            log.event("mocap_note", n)
        shown = sorted(self.display.motion_latency_s)
        if shown:
            meta["display_latency_ms"] = {
                "p50": round(1000 * shown[len(shown) // 2], 2), "p99": round(1000 * shown[int(0.99 * (len(shown) - 1))], 2),
                "n": len(shown), "what": "a frame's arrival in the listener to the display showing what it computed"}
        return {"mocap": meta}

    def _open_log(self) -> None:
        """The run folder, now that the port is open, with a copy of the robot file as it was (not only
        a path into site-packages); the events logged so far are written first."""
        if not self.log.created:
            self.log.create()
            self.log.keep_copy(self.robot.path, "robot.yaml")

    def _health_asked(self) -> float:
        """Health rounds the streaming time asked for (the first one at once), less one under way."""
        if self.opt.health_hz <= 0 or self._stream_t0 is None:
            return 0.0
        return math.floor(self.opt.health_hz * (self.clock() - self._stream_t0))

    def _readback_asked(self) -> float:
        if self.opt.readback_hz <= 0 or self._stream_t0 is None:
            return 0.0
        return self.opt.readback_hz * (self.clock() - self._stream_t0)

    def _torque_off(self, bus: Bus, log: RunLog) -> dict[int, str]:
        """Torque off on every servo, verified per servo and retried (Bus.disable_torque); logs
        what was confirmed and, by name, what was not. Returns the unconfirmed servos."""
        if not bus.is_open:
            log.event("torque_off_skipped", "the port was never opened: nothing was sent to the servos")
            return {}
        try:
            unconfirmed = bus.close()  # Bus.disable_torque, then the port is closed and unlocked
        except Exception as err:  # noqa: BLE001 - never leave without a log line
            unconfirmed = {i: f"torque-off failed: {err}" for i in self.ids}
        confirmed = [i for i in self.ids if i not in unconfirmed]
        if not unconfirmed:
            log.event("torque_off", "torque off, confirmed on every servo by reading Torque Enable back",
                      confirmed=confirmed)
        else:
            log.event("torque_off_unconfirmed", "torque-off could not be confirmed on "
                      + ", ".join(f"{servo_name(i, self.robot.servo_names)}: {why}" for i, why in unconfirmed.items())
                      + ": these servos may still hold torque", unconfirmed={str(k): v for k, v in unconfirmed.items()},
                      confirmed=confirmed)
        return unconfirmed

    def _session(self, bus: Bus, log: RunLog) -> None:
        opt, gait = self.opt, self.gait
        self.table = gait.cycle_table()  # the gait stage's setpoints (built before anything moves)
        self._stage("connect")
        bus.open()
        self._open_log()
        with bus.retrying(SETUP_RETRIES):  # set-up is not timed: a lossy bus gets more attempts
            bus.verify()  # raises RobotMismatch listing every missing or mismatched ID: before any torque
            log.event("verified", f"{len(self.ids)} servos answer with the models of {self.robot.name}")
            if not opt.dry_run:  # a dry run's virtual bus holds exactly the file's servos
                self._others_on_bus(bus)
            self._torque_found_on(bus)
            changes = bus.configure(before_release=self._before_release)
            log.event("configured", f"{len(changes)} items changed" if changes else "every item already held",
                      changes=changes)
            start = self.poller.read_pose(required=True)  # every ramp starts from positions read
        self._check_start(start)
        if self.mocap is not None:  # a wrong host or rigid body stops the run here, before torque on
            said = self.mocap.start(log)
            log.event("mocap", said)
            with contextlib.suppress(OSError):
                self.console.print(escape(said), highlight=False, soft_wrap=True)
        first = gait.angles(0.0)
        if not opt.dry_run and not opt.yes:
            log.event("confirm", "asking before torque on")
            if self.confirm is None or not self.confirm(self._move_summary(start, first)):
                raise GaitrunError("not confirmed: nothing moved (pass --yes to skip the question)")
        self.current = start
        gc.collect()  # set-up's garbage, now (untimed); then the collector leaves what exists alone while
        gc.freeze()  # streaming: a full collection walks every object (~50 ms seen under load): unfrozen at the end
        log.event("torque_on_requested", "enabling torque (Goal Position = Present Position first)")
        with held(), bus.retrying(SETUP_RETRIES):  # a signal now waits until the write is read back
            bus.torque(True)  # Goal Position = Present Position first, then torque on (read back)
            self.phase = "streaming"
            self._stream_t0 = self.clock()
            log.event("torque_on", "torque enabled")
        self._stack.enter_context(self.display)  # the live display starts after the prompt
        self.writer = bus.prepare_goal_writer(self.ids, wait_s=1.0 / opt.rate_hz)  # a full port: a period at most
        self._prepare_gait_writes()
        self.recorder = TickRecorder(log, gait, opt.rate_hz, self.table)
        self.poller.start()

        with bus.retrying(0):  # while streaming a failed read is counted, not retried
            # ramp in: from the present pose to the gait's first pose; it fixes the gait's start
            # (one period after its last tick), the origin of every row's t in every stage
            t_in = ramp_duration(start, first, opt.max_speed_dps, self._ramp_min("ramp_in_min_s"))
            self._ramp("ramp_in", start, first, t_in, phase_c=0.0, starts_gait=True)
            # the gait: phase from the time each tick is actually sent
            self._stage("gait")
            duration = opt.cycles / gait.freq_hz
            log.set_t0(self.wall_clock() - (self.clock() - self.t_gait0))  # the absolute time base of t (written at close)
            self._ticks_before_gait = self.scheduler.stats.count
            self.scheduler.run(duration, self._gait_tick, start=self.t_gait0, idle=self._idle,
                               should_stop=lambda: self.interrupts > 0)
            self.recorder.write_pending()
            # ramp out to neutral, from where the servos are
            here = self._present_or_commanded(bus)
            self._ramp_out(here)

    def _others_on_bus(self, bus: Bus) -> None:
        """Say (screen and log) which servos answer on the bus that the robot file does not use: the
        run never writes to them, so a servo left from another robot, or given a wrong ID, is named."""
        others, garbled = servos_not_in(bus, self.ids, self.robot)
        if not others and not garbled:
            return
        named = ", ".join(f"ID {f.id} ({f.model}, Protocol {f.protocol:.1f})" for f in others)
        text = (f"servos on the bus that {self.robot.name} does not use: {named or 'none answered clearly'}"
                + ("; and garbled Protocol 1.0 replies (several servos answering at once)" if garbled else "")
                + ": the run leaves them as they are (check the IDs with `gaitrun servo scan`, or unplug them)")
        if text not in self.said:
            with contextlib.suppress(OSError):
                warning(text)
            self.said.add(text)
        self.log.event("other_servos", text, servos=[f.id for f in others], garbled=garbled)

    def _torque_found_on(self, bus: Bus) -> None:
        """Say (screen and log) which servos already hold torque: a run killed with SIGKILL leaves it."""
        on = [i for i, v in bus.read_torque().items() if v]
        if on:
            text = holding_torque(on, self._names) + "; they keep it unless their EEPROM must change"
            with contextlib.suppress(OSError):
                warning(text)
            self.log.event("torque_found_on", text, servos=on)

    def _before_release(self, ids: list[int]) -> None:
        """Configure must release these servos (EEPROM writes need torque off): said before it happens."""
        text = releasing(ids, self._names)
        with contextlib.suppress(OSError):
            warning(text)
        self.log.event("releasing", text, servos=ids)

    def _present_or_commanded(self, bus: Bus) -> np.ndarray:
        """Present positions read now; the last commanded angle where a read failed."""
        pose = self.poller.read_pose(required=False)
        return np.where(np.isnan(pose), self.current, pose)

    def _check_start(self, start: np.ndarray) -> None:
        """Refuse a start pose outside the joint limits: the first goal would be the limit, reached
        at full speed."""
        out = [(j, a) for j, a in zip(self.robot.joints, start)
               if not j.limits_deg[0] - START_LIMIT_TOLERANCE_DEG <= a <= j.limits_deg[1] + START_LIMIT_TOLERANCE_DEG]
        if out:
            raise GaitrunError("start pose outside the joint limits (torque would snap it in at full speed): "
                               + ", ".join(f"{servo_name(j.id, self.robot.servo_names)} at {a:+.1f} deg, limits "
                                           f"[{j.limits_deg[0]:g}, {j.limits_deg[1]:g}]" for j, a in out)
                               + "; move the joints by hand within their limits and run again")

    def _ramp_out_after_interrupt(self, bus: Bus) -> None:
        self.log.event("interrupted", "ramping to neutral, then torque off")
        if self.writer is None:
            return  # interrupted before torque on: nothing to ramp
        with bus.retrying(0):
            here = self._present_or_commanded(bus)
        self._ramp_out(here, interruptible=False)

    def _ramp_min(self, key: str) -> float:
        """The shortest ramp (s): the run's option, else the robot file's gait default."""
        given = getattr(self.opt, key)
        return getattr(self.robot.gait, key) if given is None else given

    def _ramp_out(self, here: np.ndarray, **kwargs) -> None:
        """Ramp to neutral from ``here``, no faster than the ramps' speed limit (after the cycles or a signal)."""
        end = neutral_pose(self.robot)
        t_out = ramp_duration(here, end, self.opt.max_speed_dps, self._ramp_min("ramp_out_min_s"))
        self._ramp("ramp_out", here, end, t_out, phase_c=self._last_phase, **kwargs)

    # -- ticks ---------------------------------------------------------------------------
    def _send(self, t: float, stage: str, phase_c: float, angles: np.ndarray, contacts) -> None:
        """A ramp's tick: any pose, clipped to the joint limits."""
        angles = np.clip(angles, self.lo, self.hi)  # never beyond a joint limit, whatever the source
        self._emit(t, stage, phase_c, angles.tolist(), self.gait.angles_to_ticks(angles).tolist(), contacts)

    def _emit(self, t: float, stage: str, phase_c: float, angles: list, ticks: list, contacts) -> None:
        """Send ``ticks`` (the writer clips them to the servos' limits), log the row, count it.

        Plain Python on lists: as the scheduler calls it, once per period with the caches cold,
        every numpy call costs microseconds (benchmarks/bench_gait.py, bench_runner.py)."""
        ok = self.writer(ticks)
        if not ok:
            self.bus_errors += 1
        self.current = angles
        self.recorder.record(t, stage, phase_c, angles, contacts, ok)
        st = self.display.state
        st.ticks += 1
        st.bus_errors = self.bus_errors
        if self.display.overdue():  # else redrawn in the slack (_idle)
            self.display.refresh()

    def _prepare_gait_writes(self) -> None:
        """Every goal write of the gait stage, precomputed from the table (see :meth:`_gait_tick`):
        the phases where the goal ticks change and each piece's bytes, ~3200 x 83 B for the myriapod."""
        if self.table is None:
            return
        self._breaks, ticks = self.table.tick_pieces()
        self._frames = [self.writer.frame(v) for v in ticks]
        self._send_frame = self.writer.sender()
        self._omega = TWO_PI * self.gait.freq_hz

    def _gait_tick(self, t: float) -> None:
        """The gait stage's tick: the phase from the send time, the goal write looked up among the
        precomputed ones (``CycleTable.tick_pieces`` -> ``GoalWriter.frame``: the bytes the exact
        path, ``setpoint`` -> ``writer``, would send at this phase) and sent with one write; the
        ticks.csv row is queued (written in the slack, :meth:`_idle`); the display now and then."""
        phase_c = (self._omega * t) % TWO_PI
        self._last_phase, self._last_gait_t = phase_c, t
        ok = self._send_frame(self._frames[bisect.bisect_right(self._breaks, phase_c) - 1])
        self._current = None  # the gait's pose at _last_phase
        pending = self.recorder.pending
        pending.append((t, phase_c, ok))
        if not ok:
            self.bus_errors += 1
        if len(pending) >= self.recorder.per_cycle:  # no slack for a whole cycle: one chunk now
            self.recorder.write_pending(until=0.0)
        st = self.display.state
        st.ticks += 1
        if st.ticks % self._display_every == 0:
            self._display_t = t  # the display is updated in the slack (_idle); here only when overdue
            if self.display.overdue():
                self._gait_display(t)

    def _gait_display(self, t: float) -> None:
        """Redraw what the previous update said, then update (so the stage's last tick, cycle N of N,
        shows with the next stage, not as a cycle of its own). In the slack after a tick
        (:meth:`_idle`): the update's lateness p99 over 500 ticks and a redraw cost hundreds of µs."""
        self._display_t = None
        self.display.refresh()
        self._update_gait_state(t)

    def _update_gait_state(self, t: float) -> None:
        """The display's figures as of the gait tick at ``t`` (drawn by the next redraw)."""
        st = self.display.state
        st.bus_errors = self.bus_errors
        st.cycles_done = min(self.gait.freq_hz * t, self.opt.cycles)
        if self.display.enabled:
            stats = self.scheduler.stats
            st.overruns = stats.overruns
            st.skipped_fraction = stats.skipped_fraction()
            st.lateness_p99_ms = stats.recent(500)["lateness_ms_p99"]
            st.rate_hz = (stats.count - self._ticks_before_gait) / (t + 1.0 / self.opt.rate_hz)

    def _idle(self, budget: float) -> None:
        """The slack after a tick: readback and health (the poller), a redraw of the display if one
        is due, then queued ticks.csv rows, a batch at a time, while they fit (a quarter of a period
        is left for the next tick)."""
        until = self.clock() + budget - 0.25 / self.opt.rate_hz
        self.poller(budget)
        if self.display.fits(until):
            if self._display_t is not None:  # the gait's display update is due
                self._gait_display(self._display_t)
            else:
                self.display.refresh()
        if len(self.recorder.pending) >= BATCH and self.clock() < until:
            self.recorder.write_pending(until, self.clock)

    def _write_pending_rows(self, log: RunLog) -> None:
        """The queued ticks.csv rows, before the log closes (every exit path)."""
        if self.recorder is None:
            return
        try:
            self.recorder.write_pending()
        except Exception as err:  # noqa: BLE001 - the log must still close
            log.event("exception", f"ticks.csv rows not written: {err}", traceback=traceback.format_exc())

    def _ramp(self, stage: str, start: np.ndarray, end: np.ndarray, duration: float, *, phase_c: float,
              interruptible: bool = True, starts_gait: bool = False) -> None:
        """A raised-cosine move in whole ticks. Rows' t are from the gait's start (``t_gait0``), one
        time base for every stage, so t never goes back between stages; ``starts_gait``: the ramp in,
        which sets that start one period after its own last tick."""
        self._stage(stage)
        period = 1.0 / self.opt.rate_hz
        duration = math.ceil(duration * self.opt.rate_hz - 1e-9) * period  # the last tick lands on `end`
        start = np.clip(start, self.lo, self.hi)
        contacts = self.gait.contacts(phase_c)  # the gait is paused: its contact state holds
        sched = Scheduler(self.opt.rate_hz, clock=self.clock, sleep=self.sleep)
        t0 = self.clock()
        if starts_gait or self.t_gait0 is None:
            self.t_gait0 = self.poller.t0 = t0 + duration + period
            if self.mocap is not None:
                self.mocap.set_t0(self.t_gait0, self.opt.cycles / self.gait.freq_hz)
        offset = t0 - self.t_gait0
        sched.run(duration, lambda t: self._send(offset + t, stage, phase_c, ramp_pose(start, end, t, duration),
                                                 contacts),
                  start=t0, idle=self._idle if interruptible else None,
                  should_stop=(lambda: self.interrupts > 0) if interruptible else (lambda: False))

    def _stage(self, stage: str) -> None:
        if self.display.state.stage == "gait" and self._last_gait_t is not None:
            self._update_gait_state(self._last_gait_t)  # the next stage shows the gait's last tick, even
            self._display_t = None  # when no update found slack (a busy machine's said "cycle 0.5/1")
        self.display.state.stage = stage
        self.display.refresh(force=True)
        if self.log is not None:
            self.log.event("stage", stage)

    def _phase_error_ticks(self) -> float | None:
        """How far (in ticks) the last gait tick's phase is from the phase of its deadline."""
        lag = self.scheduler.stats.phase_lag
        return None if lag is None else float(lag * self.opt.rate_hz)

    def _move_summary(self, start: np.ndarray, first: np.ndarray) -> str:
        rows = [f"  {j.name:<12} id {j.id:>3} {j.model:<7} {s:+7.1f} -> {f:+7.1f} deg"
                for j, s, f in zip(self.robot.joints, start, first)]
        return (f"About to enable torque on {len(rows)} servos of {self.robot.name} and move them:\n"
                + "\n".join(rows) + f"\nthen stream {self.opt.cycles} cycles at {self.gait.freq_hz:g} Hz.")
