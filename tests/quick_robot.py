"""Robot files for real-process tests: a built-in robot's own file with short ramp minimums
(``gait.ramp_in_min_s`` / ``ramp_out_min_s``). Each ramp still keeps to the ramps' joint speed
limit, so it only ends sooner where the 2 s / 1 s minimums made it slower than that: a run's
endings are the same, seconds sooner."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import yaml

from gaitrun.robots.loader import resolve

RAMP_MIN_S = 0.3


def quick_robot(name: str, ramp_min_s: float = RAMP_MIN_S) -> str:
    """Path of ``name``'s robot file (same name, joints and gait) with ``ramp_min_s`` ramp minimums,
    written once per test process into a folder removed at exit."""
    out = _folder() / f"ramps-{ramp_min_s:g}s" / f"{name}.yaml"
    if not out.exists():
        data = yaml.safe_load(resolve(name).read_text())
        data["gait"] |= {"ramp_in_min_s": ramp_min_s, "ramp_out_min_s": ramp_min_s}
        out.parent.mkdir(exist_ok=True)
        out.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(out)


_made: list[Path] = []


def _folder() -> Path:
    if not _made:
        _made.append(Path(tempfile.mkdtemp(prefix="gaitrun-quick-robots-")))
        atexit.register(shutil.rmtree, _made[0], True)
    return _made[0]
