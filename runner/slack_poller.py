"""Readback (present.csv) and health polling in the slack between a run's ticks.

The scheduler offers the time left before the next deadline to :meth:`SlackPoller.__call__`.
A read is made only when it fits (1.5 x the typical cost of a successful read of its kind,
:class:`ReadCost`: one slow read under load does not defer every later one, and a cost learnt under
a load that passed is forgotten while the reads wait); one that does not fit waits for a slot with
more slack (``reads_deferred``, reported once), and no read is ever made blocking. Health is read in pieces that fit a slot: one
servo per slot, a round of every servo started at ``health_hz`` and completed over the following
slots (the wire budget, :func:`gaitrun.runner.preflight.health_shortfall`, says when they cannot fit).
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gaitrun.driver.bus import Bus, Health
from gaitrun.driver.bus_errors import AdapterUnplugged, BusError, ServoError, ServoHardwareError, servo_name
from gaitrun.robots import Robot
from gaitrun.runner.display import RunState
from gaitrun.runner.runlog import CsvStream, RunLog, decimals
from gaitrun.runner.scheduler import READ_SLACK_FACTOR

LOST_AFTER_S = 2.0  # a servo failing every read for this long (and at least LOST_MIN_READS reads) is lost
LOST_MIN_READS = 3
RELEARN_S = 1.0  # a kind of read waiting for slack this long gives one learnt cost back to the seed (ReadCost)


class ServoLost(ServoError):
    """A servo stopped answering for LOST_AFTER_S seconds while streaming (its reason names it)."""

    def __str__(self) -> str:
        return f"{self.op}: {self.reason}"


@dataclass
class ReadCost:
    """The typical duration of a successful read of one kind: the median of the last five, seeded
    with three of ``seed_s`` (the wire budget's), so an isolated slow read is ignored and three in a
    row are believed. A kind that waits for slack makes no reads to learn from, so while it waits,
    each RELEARN_S gives one learnt sample back to the seed (:meth:`waited`): a cost learnt under a
    load that has passed does not stop that kind of read for the rest of the run."""

    seed_s: float
    recent: deque = field(init=False)
    waiting_since: float | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.recent = deque([self.seed_s] * 3, maxlen=5)

    @property
    def typical(self) -> float:
        return statistics.median(self.recent)

    def took(self, seconds: float) -> None:
        """A successful read took ``seconds``."""
        self.recent.append(seconds)
        self.waiting_since = None

    def waited(self, now: float) -> None:
        """A due read did not fit at ``now``."""
        if self.waiting_since is None:
            self.waiting_since = now
        elif now - self.waiting_since >= RELEARN_S:
            self.recent.append(self.seed_s)
            self.waiting_since = now


class SlackPoller:
    """Reads present positions at ``readback_hz`` and health at ``health_hz`` (0: never) when there is slack.

    ``read_errors`` counts failed reads (logged, never retried while streaming), ``reads_deferred``
    the times a due read had to wait, ``readback_reads`` the present.csv rows with at least one
    angle, ``health_reads`` the servos' health read and ``health_rounds`` the rounds completed
    (every servo read); ``t0`` is the gait's start, the origin of present.csv's ``t``. While
    ``streaming()``, a servo whose every read fails for LOST_AFTER_S seconds (and LOST_MIN_READS
    reads) raises :class:`ServoLost`. ``read_cost_s`` / ``health_cost_s``: the wire budget's cost of
    a readback / of one servo's health read (:class:`~gaitrun.runner.preflight.WireBudget`).
    """

    def __init__(self, bus: Bus, robot: Robot, log: RunLog, state: RunState, *, readback_hz: float,
                 health_hz: float, clock: Callable[[], float] = time.monotonic, read_cost_s: float = 0.002,
                 health_cost_s: float = 0.0005, streaming: Callable[[], bool] = lambda: True) -> None:
        self.bus, self.robot, self.log, self.state, self.clock = bus, robot, log, state, clock
        self.streaming = streaming
        self.readback_reads = 0
        self._silent_since: dict[int, tuple[float, int]] = {}  # servo -> (first failed read, failed reads)
        self.ids = [j.id for j in robot.joints]
        self.readback_hz, self.health_hz = readback_hz, health_hz
        self.readback_cost, self.health_cost = ReadCost(read_cost_s), ReadCost(health_cost_s)
        self.health_reads = self.health_rounds = 0
        self._round: list[int] = []  # the servos the current health round has still to read
        self._round_health: list[Health] = []  # what it has read
        self.read_errors = 0
        self.reads_deferred = 0
        self.t0: float | None = None
        self.present: CsvStream | None = None
        self._next_readback = math.inf
        self._next_health = math.inf

    def start(self) -> None:
        """Open present.csv (with readback) and make the first reads due now."""
        now = self.clock()
        if self.readback_hz > 0:
            self.present = self.log.open_present(["t", *self.robot.joint_names],
                                                 flush_every=max(1, int(self.readback_hz)))
            self._next_readback = now
        if self.health_hz > 0:
            self._next_health = now

    def __call__(self, budget: float) -> None:
        """One read within ``budget`` seconds of slack, when one is due and fits: the next servo of
        the health round (a round begins every 1 / health_hz), else (or when that does not fit) a readback."""
        now = self.clock()
        if not self._round and now >= self._next_health:
            self._round, self._round_health = list(self.ids), []
            self._next_health = now + 1.0 / self.health_hz
        if self._round and self._fits(budget, self.health_cost, now):
            self.poll_health(self._round.pop(0))
            return
        if now < self._next_readback or not self._fits(budget, self.readback_cost, now):
            return
        self._next_readback = now + 1.0 / self.readback_hz
        pose = self.read_pose(required=False)
        t = now - (self.t0 if self.t0 is not None else now)
        self.present.write(f"{t:.6f}," + decimals(pose))
        if not np.isnan(pose).all():
            self.readback_reads += 1

    def _fits(self, budget: float, cost: ReadCost, now: float) -> bool:
        """Whether a read of typical cost ``cost`` fits ``budget`` with the margin; a due read that
        does not is deferred (counted, said once), never made."""
        if budget >= READ_SLACK_FACTOR * cost.typical:
            return True
        self.reads_deferred += 1
        cost.waited(now)
        if self.reads_deferred == 1:
            self.log.event("reads_deferred", f"a read takes {cost.typical * 1e3:.1f} ms but only "
                           f"{budget * 1e3:.1f} ms are free between ticks: reads wait for slack (set the FTDI "
                           "latency timer to 1 ms, or lower --rate / --readback)")
        return False

    @property
    def read_cost(self) -> float:
        """Typical duration of a successful readback (:class:`ReadCost`)."""
        return self.readback_cost.typical

    def _timed(self, read: Callable[[], object], cost: ReadCost):
        """``read()``, keeping the typical cost of a successful read (timeouts are failures, not cost)."""
        t = self.clock()
        out = read()
        cost.took(self.clock() - t)
        return out

    def read_pose(self, required: bool) -> np.ndarray:
        """Present joint angles (deg); a failed read raises when ``required``, else is logged and gives NaN."""
        try:
            ticks = self._timed(lambda: self.bus.read_positions(self.ids), self.readback_cost)
        except (AdapterUnplugged, ServoHardwareError):
            raise
        except BusError as err:
            if required:
                raise
            self.read_errors += 1
            self.log.event("read_failed", str(err))
            self._read_failed(err)
            return np.full(len(self.ids), np.nan)
        self._silent_since.clear()  # every servo answered
        return np.array([j.to_deg(ticks[j.id]) for j in self.robot.joints], dtype=float)

    def _read_failed(self, err: BusError) -> None:
        """Count a servo's consecutive failed reads; ServoLost once they span LOST_AFTER_S seconds."""
        servo = getattr(err, "servo", None)
        if servo is None or not self.streaming():
            return
        now = self.clock()
        first, count = self._silent_since.get(servo, (now, 0))
        self._silent_since[servo] = (first, count + 1)  # until that servo answers
        if count + 1 >= LOST_MIN_READS and now - first >= LOST_AFTER_S:
            names = self.robot.servo_names
            raise ServoLost(servo, "streaming", f"servo lost: {servo_name(servo, names)} has not answered "
                            f"{count + 1} reads over {now - first:.1f} s (cable, power or ID); torque off on the rest",
                            name=names.get(servo, ""))

    def poll_health(self, servo_id: int) -> None:
        """One servo's voltage, temperature and faults, a piece of the health round; a fault raises
        ServoHardwareError. A round's last piece updates the display and logs the round."""
        try:
            (health,) = self._timed(lambda: self.bus.read_health([servo_id]), self.health_cost)
        except (AdapterUnplugged, ServoHardwareError):
            raise
        except BusError as err:
            self.read_errors += 1
            self.log.event("health_failed", str(err))
            self._read_failed(err)
        else:
            self._silent_since.pop(servo_id, None)
            self.health_reads += 1
            if health.errors:
                raise ServoHardwareError(health.id, "health", list(health.errors),
                                         name=self.robot.servo_names.get(health.id, ""))
            self._round_health.append(health)
        if not self._round:
            self._end_round()

    def _end_round(self) -> None:
        """Show and log what a finished round read (its failed pieces were logged as they failed; a
        round whose last servo failed once ended unshown, and the display said "max –" all run)."""
        if not self._round_health:
            return
        self.health_rounds += len(self._round_health) == len(self.ids)  # counted: rounds of every servo
        hot = max(self._round_health, key=lambda h: h.temperature)
        low = min(self._round_health, key=lambda h: h.voltage)
        self.state.hottest = f"{hot.temperature:.0f} °C {servo_name(hot.id, self.robot.servo_names)}"
        self.state.lowest_voltage = f"{low.voltage:.1f} V {servo_name(low.id, self.robot.servo_names)}"
        self.log.event("health", "", hottest_id=hot.id, temperature_c=hot.temperature, lowest_id=low.id,
                       voltage_v=low.voltage, servos=len(self._round_health))
