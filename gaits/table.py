"""Gait-table CSV: the column layout shared by `gaitrun table` and the runner's ticks.csv."""

from __future__ import annotations

from typing import TextIO

import numpy as np

from gaits.gait import Gait



def write_table(gait: Gait, fh: TextIO, samples: int = 100) -> None:
    """Header + one row per sample at phase_c = 2 pi k / samples."""
    rows = gait.table(samples)
    n_float = 2 + len(gait.joint_names)
    fh.write(",".join(gait.columns) + "\n")
    for row in rows:
        fh.write(",".join([*(f"{v:.6f}" for v in row[:n_float]), *(str(int(v)) for v in row[n_float:])]) + "\n")


def read_table(path) -> tuple[list[str], np.ndarray]:
    """Columns and values of a gait table (or any numeric CSV with one header line)."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
