"""Live display of a run: progress over cycles and the bus's vital signs.

On a terminal, two lines redrawn a few times a second, designed for 80 columns, and a third with
live motion capture (``--mocap``: what the listener has computed, read here, never waited for)::

    gait     ━━━━━━━━━━━━━━━━──────  cycle 3.2/5  99.9 Hz  0.41 ms late p99  overruns 0
    bus errors 0  max 41 °C P2.shoulder (ID 4)  min 7.4 V body1 (ID 7)
    mocap    travelled 0.353 m (1.41 BL)  0.4707 BL/cycle over 3 cycles

Piped (a log of an unattended run), one plain line per stage change and per gait cycle (at
least every :data:`PIPE_EVERY_S` seconds). Nothing is shown when the display is off (``--quiet``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

from rich.console import Console
from rich.live import Live
from rich.text import Text

from gaitrun.stop_signals import silence_hung_up_terminal

PIPE_EVERY_S = 5.0  # a piped line at least this often while a cycle lasts longer
STREAM_LOST_S = 1.0  # the motion shown is older than this: the line says the stream is lost
WIDTH = 80  # the width the live lines are laid out for


@dataclass
class RunState:
    """What the runner knows right now; plain attributes, cheap to update from the tick loop."""

    stage: str = "starting"
    cycles_done: float = 0.0
    cycles: int = 0
    ticks: int = 0
    rate_hz: float = 0.0
    lateness_p99_ms: float = 0.0  # last 500 ticks, against the deadline awaited
    overruns: int = 0
    skipped_fraction: float = 0.0  # ticks skipped / ticks due
    bus_errors: int = 0
    hottest: str = "–"  # e.g. "41 °C P2.shoulder (ID 4)"
    lowest_voltage: str = "–"  # e.g. "7.4 V body1 (ID 7)"

    def vitals(self) -> str:
        return f"bus errors {self.bus_errors}  max {self.hottest}  min {self.lowest_voltage}"

    def progress(self) -> str:
        """Once ticks are skipped, ``skipped N (x %)`` takes the place of ``overruns N`` (the same count:
        an overrun skips ticks), so the line keeps its length."""
        skipped = f"skipped {self.overruns} ({self.skipped_fraction:.1%})" if self.skipped_fraction \
            else f"overruns {self.overruns}"
        return (f"cycle {self.cycles_done:.1f}/{self.cycles}  {self.rate_hz:.1f} Hz  "
                f"{self.lateness_p99_ms:.2f} ms late p99  {skipped}")


REDRAW_S = 0.25  # the live lines are redrawn at most this often
OVERDUE_S = 1.0  # ... and in a tick only when a stream has left no slack to redraw in for this long
REDRAW_GUESS_S = 1e-3  # a redraw's cost before one is measured (a terminal's: ~0.7 ms here)
REDRAW_DECAY = 0.8  # per redraw, the remembered cost decays towards the latest


class RunDisplay:
    """Live two-line display on a terminal, one line per cycle when piped, nothing when disabled."""

    motion = None  # live motion capture: an object with .live (LiveMotion | None) and .clock (the runner sets it)

    def __init__(self, console: Console, cycles: int, enabled: bool, clock: Callable[[], float] = time.monotonic):
        self.console = console
        self.clock = clock  # the run's clock: redraws and piped lines are timed as its ticks are
        self.enabled = enabled
        self.live = enabled and console.is_terminal
        self.state = RunState(cycles=cycles)
        self._last = 0.0
        self.redraw_s = REDRAW_GUESS_S  # how long a redraw takes (the longest recent one, decaying)
        self._printed_stage = ""
        self._printed_cycle = 0
        self._printed_at = 0.0
        self._live = Live(console=console, auto_refresh=False, transient=False) if self.live else None
        self._shown = False  # between __enter__ and __exit__ (the runner enters after its prompt)
        self.motion_latency_s: list[float] = []  # a frame's arrival to the display, per LiveMotion shown
        self._motion_shown = None
        self._printed_motion = 0

    def __enter__(self) -> "RunDisplay":
        if self._live is not None:
            self._live.start()
        self._shown = True
        return self

    def __exit__(self, *exc) -> None:
        self.refresh(force=True)
        self._shown = False
        if self._live is not None:
            self._live.stop()

    def overdue(self) -> bool:
        """Whether the display has not been redrawn for OVERDUE_S: a stream redraws in its slack
        (a redraw costs ~0.7 ms, most of a 1000 Hz period), and in a tick only when it has had no
        slack for that long."""
        return self.enabled and self._shown and self.clock() - self._last >= OVERDUE_S

    def refresh(self, force: bool = False) -> None:
        """Redraw at most every REDRAW_S (cheap to call often: one clock reading when not due)."""
        if not (self.enabled and self._shown):
            return
        now = self.clock()
        if not force and now - self._last < REDRAW_S:
            return
        self._last = now
        try:
            if self._live is not None:
                self._live.update(self.render(min(self.console.width, WIDTH)), refresh=True)
            else:
                self._pipe_line(now, force)
        except OSError:  # the terminal is gone (closed before its SIGHUP arrives): the run goes on unseen
            self.enabled = False
            silence_hung_up_terminal()
        self.redraw_s = max(self.clock() - now, REDRAW_DECAY * self.redraw_s)

    def fits(self, until: float) -> bool:
        """Whether a redraw (as long as the recent ones) would end by ``until``: a stream's slack."""
        return self.clock() + self.redraw_s <= until

    def render(self, width: int = WIDTH) -> Text:
        """The two live lines, laid out for ``width`` columns (the bar takes what is left)."""
        s = self.state
        head = f"{s.stage:<8} "
        tail = f"  {s.progress()}"
        bar_width = max(0, width - len(head) - len(tail))  # the bar gives way: a line never outgrows the width
        frac = 0.0 if not s.cycles else min(max(s.cycles_done / s.cycles, 0.0), 1.0)
        filled = int(round(frac * bar_width))
        text = Text(head, style="bold")
        text.append("━" * filled, style="green")
        text.append("─" * (bar_width - filled), style="dim")
        text.append(tail)
        text.truncate(width)
        vitals = Text(s.vitals())
        vitals.truncate(width)
        lines = [text, vitals]
        if self.motion is not None:
            mocap = Text("mocap    ", style="bold")
            mocap.append(self._motion_line())
            mocap.truncate(width)
            lines.append(mocap)
        return Text("\n").join(lines)

    def _motion_line(self) -> str:
        """The motion capture's line; the first time a LiveMotion is shown, its latency is kept."""
        live, clock = self.motion.live, self.motion.clock
        if live is None:
            return "waiting for the gait's frames"
        now = clock()
        if live is not self._motion_shown:
            self._motion_shown = live
            self.motion_latency_s.append(now - live.arrival)
        lost = now - live.arrival
        return live.line() + (f"  (no frame for {lost:.1f} s)" if lost > STREAM_LOST_S else "")

    def _pipe_line(self, now: float, force: bool) -> None:
        s = self.state
        cycle = int(math.floor(s.cycles_done + 1e-9))
        live = self.motion.live if self.motion is not None else None
        analysed = live.cycles + live.dropped if live is not None else 0  # a cycle the motion capture completed
        new = cycle > self._printed_cycle or analysed > self._printed_motion
        due = (s.stage != self._printed_stage or (s.stage == "gait" and new) or now - self._printed_at >= PIPE_EVERY_S)
        if not due and not force:
            return
        if force and s.stage == self._printed_stage and not new:
            return  # nothing new since the last line
        self._printed_stage, self._printed_cycle, self._printed_at = s.stage, cycle, now
        self._printed_motion = analysed
        mocap = f"; mocap: {self._motion_line()}" if self.motion is not None else ""
        self.console.print(Text(f"{s.stage}: {s.progress()}; {s.vitals()}{mocap}"), highlight=False, soft_wrap=True)
