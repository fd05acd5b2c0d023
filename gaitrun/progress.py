"""Progress bars for long work (scan, campaign analysis): on a terminal only, on stderr, gone when done.

Lower layers report progress through a plain callback ``(stage, done, total)``; this module turns
it into one rich bar per stage. Nothing is drawn when stderr is piped or the command prints JSON,
so logs of unattended runs and machine output stay clean.
"""

from __future__ import annotations

import contextlib
from typing import Callable, Iterator

Update = Callable[[str, int, int], None]


@contextlib.contextmanager
def progress_bars(unit: str, *, quiet: bool = False) -> Iterator[Update]:
    """``update(stage, done, total)`` drawing a transient bar per stage: ``stage ━━━  done/total unit  0:00:03``."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    err = Console(stderr=True)
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(),
                  TextColumn(unit, markup=False), TimeElapsedColumn(), console=err, transient=True,
                  disable=quiet or not err.is_terminal) as bar:
        tasks: dict[str, int] = {}

        def update(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield update
