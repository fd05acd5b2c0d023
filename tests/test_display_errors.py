"""A run whose live display fails at its close: a terminal that is gone (OSError) is no reason to
stop, any other exception is a bug that must surface, and either way the torque-off and the run
log come first (Torque Enable read back with the raw SDK)."""

from __future__ import annotations

import json

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler
from rich.console import Console

from gaitrun.driver.virtual import VirtualBus
from gaitrun.gaits import make_gait, rule
from gaitrun.robots import load_robot
from gaitrun.runner.display import RunDisplay
from gaitrun.runner.experiment import Experiment, RunOptions


def torque_enable(port: str, robot) -> dict[int, int | None]:
    """Torque Enable (address 24 on the XL-320 and the AX-12A) of every joint, by the raw SDK."""
    ph = PortHandler(port)
    assert ph.openPort() and ph.setBaudRate(robot.bus.baud_rate)
    out: dict[int, int | None] = {}
    try:
        for j in robot.joints:
            out[j.id] = None
            for _ in range(3):  # a read the loaded machine delays is asked again, not taken as the state
                value, result, _err = PacketHandler(j.protocol).read1ByteTxRx(ph, j.id, 24)
                if result == COMM_SUCCESS:
                    out[j.id] = value
                    break
    finally:
        ph.closePort()
    return out


@pytest.mark.parametrize("failure", [OSError(5, "Input/output error"), RuntimeError("a bug in the display")],
                         ids=["terminal gone", "display bug"])
def test_a_display_failing_at_close_never_skips_the_torque_off(failure, tmp_path, monkeypatch, simulated_runs):
    def close(self, *exc):
        raise failure

    monkeypatch.setattr(RunDisplay, "__exit__", close)
    robot = load_robot("quadruped")
    gait = make_gait(robot, 0.75, 0.25, rule(robot, 0.75, 0.25), freq_hz=2.0)
    options = RunOptions(log_dir=tmp_path, dry_run=True, quiet=True, cycles=1, rate_hz=50.0, ramp_in_min_s=0.3,
                         allow_fast=True)
    with VirtualBus.from_robot(robot) as vb:
        experiment = Experiment(robot, gait, options, Console(quiet=True))
        if isinstance(failure, OSError):
            result = experiment.run(vb.port)
            assert (result.stop_reason, result.exit_code) == ("completed", 0)
        else:
            with pytest.raises(RuntimeError) as raised:
                experiment.run(vb.port)
            assert raised.value is failure
        assert set(torque_enable(vb.port, robot).values()) == {0}
    (run_dir,) = tmp_path.iterdir()
    meta = json.loads((run_dir / "meta.json").read_text())
    kinds = [json.loads(line)["kind"] for line in open(run_dir / "events.jsonl")]
    assert kinds[-2:] == ["torque_off", "stop"]  # confirmed off on every servo, then the log closed
    if isinstance(failure, OSError):
        assert meta["stop_reason"] == "completed" and "exception" not in kinds
    else:
        assert meta["stop_reason"] == "error: unexpected RuntimeError in the display: a bug in the display"
        assert kinds.index("exception") < kinds.index("torque_off")
