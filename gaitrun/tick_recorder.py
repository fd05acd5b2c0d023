"""ticks.csv: one row per tick sent, in the gait table's layout (:func:`gaits.table.row_format`).

Columns: ``t`` (s from the gait's start; negative during the ramp in), ``stage``, the gait-table
columns of :attr:`Gait.columns` (angles as sent, after clipping to the joint limits, 4 decimals),
then ``ok`` (0 when the SDK reported a transmit failure).
"""

from __future__ import annotations

import math
from typing import Sequence

from gaitrun.driver.runlog import CsvStream, RunLog, signless_zeros
from gaitrun.gaits import Gait
from gaitrun.gaits.table import row_format

ANGLE_DIGITS = 4  # 1e-4 deg, far below one tick (0.088 deg on the X series)
TWO_PI = 2.0 * math.pi


def tick_columns(gait: Gait) -> list[str]:
    """The ticks.csv header: ``t, stage``, the gait table's columns, ``ok``."""
    return ["t", "stage", *gait.columns, "ok"]


class TickRecorder:
    """Writes ticks.csv into a run log, flushed once per gait cycle."""

    def __init__(self, log: RunLog, gait: Gait, rate_hz: float) -> None:
        self._row = "%.6f,%s," + row_format(gait, ANGLE_DIGITS) + ",%d"
        self._phase_offset = gait.phase_offset
        per_cycle = max(1, int(round(rate_hz / gait.freq_hz)))
        self.csv: CsvStream = log.open_ticks(tick_columns(gait), flush_every=per_cycle)

    def record(self, t: float, stage: str, phase_c: float, angles: Sequence[float], contacts: Sequence[int],
               ok: bool) -> None:
        """One tick: time, stage, the gait-table row at ``phase_c`` for the pose sent, and ``ok``."""
        phase_b = (phase_c + self._phase_offset) % TWO_PI  # hildebrand.body_phase, on a float (tick path)
        self.csv.write(signless_zeros(self._row % (t, stage, phase_c, phase_b, *angles, *contacts, ok)))
