"""`gaitrun campaign fit-model` and ground overlays (issue 23): synthetic trials made from a
ground of known friction ratio (2.0) plus noise give that ratio back within the stated
uncertainty; the robot file is never changed; the overlay moves predict's answer to the truth."""

import csv
import dataclasses
import hashlib
import json
import math
import multiprocessing
import signal
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest
import yaml
from simulated import runs_on_a_simulated_clock

from gaitrun.cli import main
from gaitrun.gaits import hildebrand as hb
from gaitrun.gaits.mechanics.predict import predict
from gaitrun.robots import load_robot
from gaitrun.robots.ground_overlay import apply_overlay
from gaitrun.tracking.campaign_plan import load_plan

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
TRUE_RATIO = 2.0
GAITS = [(0.5, 0.1, "rule"), (0.5, 0.3, "rule"), (0.5, 0.5, "rule"), (0.5, 0.7, "rule"), (0.5, 0.1, "none")]


def _robot_file(tmp_path: Path, ratio: float) -> Path:
    """The myriapod with an assumed friction ratio (its lateral mu), as a user's robot file."""
    data = yaml.safe_load((ROBOTS / "myriapod.yaml").read_text())
    data["ground"]["params"]["mu_lateral"] = ratio * data["ground"]["params"]["mu_forward"]
    path = tmp_path / "myriapod.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _synthetic_campaign(tmp_path: Path, robot_file: Path, seed: int = 1, cycles: int = 8, repeats: int = 2,
                        noise_bl: float = 0.02, noise_yaw: float = 0.01, truth_params: dict | None = None,
                        gaits=GAITS) -> Path:
    """A campaign folder as `campaign run` + `campaign analyze` leave it, for trials walked on a
    ground of ratio TRUE_RATIO (or ``truth_params``): each cycle's BL/cycle and yaw = the model's
    (predict, at the truth) plus Gaussian noise."""
    robot = load_robot(str(robot_file))
    p = dict(robot.ground.params)
    truth = dataclasses.replace(robot, ground=dataclasses.replace(
        robot.ground, params=MappingProxyType(p | (truth_params or {"mu_lateral": TRUE_RATIO * p["mu_forward"]}))))
    rng = np.random.default_rng(seed)
    folder = tmp_path / "campaign"
    (folder / "analysis").mkdir(parents=True)
    index, results, per_cycle = [], [], []
    trial = 0
    for g, (D, phi, body) in enumerate(gaits):
        off = float(hb.rule_phase_offset(phi)) if body == "rule" else None
        ref = predict(truth, D, phi, body=body)
        for _ in range(repeats):
            trial += 1
            run = f"run{trial:02d}"
            (folder / run).mkdir()
            (folder / run / "meta.json").write_text(json.dumps(
                {"robot": robot.name, "robot_file": str(robot_file), "cycles": cycles,
                 "gait": {"D": D, "phi": phi, "body": body, "phase_offset": off, "freq_hz": 0.5}}))
            index.append({"trial": trial, "gait": f"g{g}", "run": run, "status": "completed"})
            bl = ref.bl_per_cycle + noise_bl * rng.standard_normal(cycles)
            yaw = ref.yaw_per_cycle + noise_yaw * rng.standard_normal(cycles)
            per_cycle += [(trial, i, b, math.degrees(y)) for i, (b, y) in enumerate(zip(bl, yaw))]
            results.append({"kind": "trial", "trial": trial, "gait": f"g{g}", "D": D, "phi": phi, "body": body,
                            "phase_offset": "" if off is None else off, "n_cycles": cycles, "bl_mean": bl.mean()})
    for name, rows in (("campaign.csv", index), ("analysis/results.csv", results)):
        with open(folder / name, "w", newline="") as f:
            w = csv.DictWriter(f, list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    with open(folder / "analysis" / "cycles.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["trial", "cycle", "bl", "yaw_deg"])
        w.writerows(per_cycle)
    return folder


def test_fit_model_recovers_a_known_ratio_within_its_uncertainty(tmp_path, capsys):
    robot_file = _robot_file(tmp_path, 1.0)  # the file assumes ratio 1; the ground has 2
    before = hashlib.sha256(robot_file.read_bytes()).hexdigest()
    folder = _synthetic_campaign(tmp_path, robot_file)
    assert main(["campaign", "fit-model", str(folder), "--bootstrap", "60", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["start"] == pytest.approx(1.0)
    assert 0 < out["sd"] < 0.3  # the trials pin the ratio
    assert abs(out["fitted"] - TRUE_RATIO) <= 2 * out["sd"]
    assert out["loto_rms_bl_after"] < 0.5 * out["loto_rms_bl_before"]
    overlay = Path(out["overlay"])
    assert overlay == tmp_path / "myriapod.ground.yaml"  # beside the robot file
    assert hashlib.sha256(robot_file.read_bytes()).hexdigest() == before  # never changed
    # the overlay moves predict to the ground the trials were made on
    assert main(["predict", str(robot_file), "--D", "0.5", "--phi", "0.1", "--body", "rule", "--ground", str(overlay),
                 "--json"]) == 0
    fitted = json.loads(capsys.readouterr().out)["bl_per_cycle"]
    robot = load_robot(str(robot_file))
    p = dict(robot.ground.params)
    truth = dataclasses.replace(robot, ground=dataclasses.replace(
        robot.ground, params=MappingProxyType(p | {"mu_lateral": TRUE_RATIO * p["mu_forward"]})))
    true_bl = predict(truth, 0.5, 0.1, body="rule").bl_per_cycle
    assumed_bl = predict(robot, 0.5, 0.1, body="rule").bl_per_cycle
    assert abs(fitted - true_bl) < 0.25 * abs(assumed_bl - true_bl)
    # campaign suggest: a campaign file ready for `campaign run`, no gait already tried
    assert main(["campaign", "suggest", str(folder), "-n", "4"]) == 0
    capsys.readouterr()
    plan = load_plan(folder / "suggested.yaml")
    gaits = [(g.D, g.phi, g.body) for g in plan.gaits]
    assert len(gaits) == 4 and not set(gaits) & set(GAITS)
    assert Path(plan.robot) == robot_file


def fit_and_suggest(folder: Path, capsys, *where: str) -> tuple[dict, bytes, bytes]:
    """`campaign fit-model --json` then `campaign suggest` on ``folder``, their cells run ``where``
    (--jobs K, --scheduler ADDRESS): the fit's JSON, the overlay's bytes and suggested.yaml's."""
    assert main(["campaign", "fit-model", str(folder), "--bootstrap", "20", "--json", *where]) == 0
    fit = json.loads(capsys.readouterr().out)
    overlay = Path(fit["overlay"]).read_bytes()
    assert main(["campaign", "suggest", str(folder), "-n", "4", *where]) == 0
    capsys.readouterr()
    return fit, overlay, (folder / "suggested.yaml").read_bytes()


def test_fit_model_and_suggest_are_the_same_to_the_bit_on_two_worker_processes(tmp_path, capsys, monkeypatch):
    """--jobs 2 runs every model cell in a worker process (each goes through the pool) and files it
    by its key, not by when it finished: the fit, the overlay and the suggestion equal --jobs 1's."""
    from gaitrun.gaits.mechanics.executors import PoolExecutor
    from gaitrun.tracking.model_fit import GRID

    folder = _synthetic_campaign(tmp_path, _robot_file(tmp_path, 1.0), repeats=1, cycles=4)
    one = fit_and_suggest(folder, capsys, "--jobs", "1")
    submitted = []
    submit = PoolExecutor.submit
    monkeypatch.setattr(PoolExecutor, "submit", lambda self, fn, *args: submitted.append(args) or submit(self, fn, *args))
    two = fit_and_suggest(folder, capsys, "--jobs", "2")
    # fit-model: each distinct gait at each grid value; suggest (the coupled myriapod: D 0.5 only):
    # 10 Phi_lat x 2 bodies, none of them tried, each on 3 grounds (fitted, 16th and 84th percentile)
    assert len(submitted) == len(set(GAITS)) * GRID + 10 * 2 * 3
    assert two == one
    assert one[0]["trials"] == len(GAITS) and b"gaits:" in one[2]


def _blocked_cell(*_args) -> None:
    """A model cell that never finishes: its worker computes until it is ended."""
    signal.pause()


def test_ctrl_c_during_fit_model_ends_its_workers(tmp_path, capsys, monkeypatch):
    """Ctrl-C while the cells run (raised in the command once every cell is handed to the two workers,
    busy in cells that never end): one line, exit 130, no overlay, and the workers ended, not left
    computing."""
    from gaitrun.gaits.mechanics import executors
    from gaitrun.tracking import model_fit

    folder = _synthetic_campaign(tmp_path, _robot_file(tmp_path, 1.0), repeats=1, cycles=3)
    others = set(multiprocessing.active_children())
    workers = []
    submit_all = executors.results

    def ctrl_c_once_submitted(executor, fn, tasks):
        submit_all(executor, fn, tasks)  # submits every cell to the pool at once
        workers.extend(set(multiprocessing.active_children()) - others)
        raise KeyboardInterrupt

    monkeypatch.setattr(model_fit, "gait_travel", _blocked_cell)
    monkeypatch.setattr(executors, "results", ctrl_c_once_submitted)
    try:
        assert main(["campaign", "fit-model", str(folder), "--jobs", "2"]) == 130
        assert capsys.readouterr().err.strip() == "interrupted: stopped by Ctrl-C"
        assert len(workers) == 2 and not any(w.is_alive() for w in workers)
        assert not (tmp_path / "myriapod.ground.yaml").exists()
    finally:
        for w in workers:  # a failed stop would leave them blocked
            w.kill()


def test_fit_model_refuses_what_it_cannot_fit(tmp_path, capsys):
    """A ground with no free parameter (isotropic Coulomb) and a campaign not analysed: one-line errors."""
    robot_file = _robot_file(tmp_path, 1.0)
    folder = _synthetic_campaign(tmp_path, robot_file, repeats=1, cycles=3)
    (folder / "analysis" / "cycles.csv").unlink()
    assert main(["campaign", "fit-model", str(folder)]) != 0
    err = capsys.readouterr().err
    assert "campaign analyze" in err and "Traceback" not in err
    from gaitrun.errors import GaitrunError
    from gaitrun.tracking.model_fit import free_parameter

    with pytest.raises(GaitrunError, match="nothing to fit"):
        free_parameter(load_robot("sidewinder"))
    assert free_parameter(load_robot("quadruped")).name == "belly_load_fraction"


def test_ground_overlay_checks_its_robot(tmp_path):
    robot = load_robot("hexapod")
    bad = tmp_path / "x.ground.yaml"
    bad.write_text(yaml.safe_dump({"robot": "myriapod", "ground": {"model": "anisotropic_coulomb",
                                                                   "params": {"mu_lateral": 0.9}}}))
    from gaitrun.errors import GaitrunError

    with pytest.raises(GaitrunError, match="fitted for robot 'myriapod'"):
        apply_overlay(robot, bad)
    bad.write_text(yaml.safe_dump({"robot": "hexapod", "ground": {"model": "anisotropic_coulomb",
                                                                  "params": {"mu_sideways": 0.9}}}))
    with pytest.raises(GaitrunError, match="unknown ground parameter 'mu_sideways'"):
        apply_overlay(robot, bad)
    good = tmp_path / "hexapod.ground.yaml"
    good.write_text(yaml.safe_dump({"robot": "hexapod", "ground": {"model": "anisotropic_coulomb",
                                                                   "params": {"mu_lateral": 0.9}}}))
    assert apply_overlay(robot, good).ground.params["mu_lateral"] == 0.9
    assert robot.ground.params["mu_lateral"] == 0.6


def test_predict_sensitivity_moves_with_the_ground(capsys):
    """--sensitivity: each ground parameter scaled alone, the gait held; scaling every mu together
    would change nothing (only ratios matter), so mu_forward x 1.25 equals the other two x 0.8."""
    assert main(["predict", "myriapod", "--D", "0.5", "--phi", "0.1", "--body", "rule", "--sensitivity", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    moves = {(m["parameter"], m["factor"]): m["bl_per_cycle"] for m in out["sensitivity"]}
    assert set(moves) == {(k, f) for k in ("mu_forward", "mu_backward", "mu_lateral") for f in (0.8, 1.25)}
    assert moves[("mu_lateral", 1.25)] < out["bl_per_cycle"] < moves[("mu_lateral", 0.8)]  # ratio 2 -> 3: slower


@pytest.mark.long
def test_virtual_lab_campaign_analyze_fit_model_end_to_end(tmp_path, capsys):
    """The whole loop on the virtual lab: a hexapod campaign run on the virtual bus (its file
    assumes mu_lateral / mu_forward = 1), Motive takes of each trial walking at the BL/cycle the
    model gives on a ground of ratio 2 (noise-free), `campaign analyze` (cycles.csv), then
    `campaign fit-model`: ratio 2 comes back, and `campaign analyze --ground` predicts the takes."""
    from datetime import datetime, timedelta, timezone

    from rich.console import Console

    from gaitrun.driver.virtual import VirtualBus
    from gaitrun.runner.campaign_trials import run_trials
    from gaitrun.runner.experiment import RunOptions
    from gaitrun.tracking.campaign_plan import read_index, resume, write_index
    from gaitrun.tracking.motive_writer import walking_take

    data = yaml.safe_load((ROBOTS / "hexapod.yaml").read_text())
    data["ground"]["params"]["mu_lateral"] = data["ground"]["params"]["mu_forward"]  # assumed ratio 1
    robot_file = tmp_path / "hexapod.yaml"
    robot_file.write_text(yaml.safe_dump(data))
    plan_path = tmp_path / "sweep.yaml"
    plan_path.write_text(f"robot: {robot_file}\ndefaults: {{freq: 2, cycles: 3, rate: 50, trials: 1, D: 0.5}}\n"
                         f"grid:\n  phi: [0.1, 0.3, 0.5]\n  body: [none, rule]\n")
    folder = tmp_path / "sweep"
    plan = load_plan(plan_path)
    trials = resume(plan, folder, plan.trials())
    folder.mkdir()
    write_index(folder, trials)
    robot = load_robot(str(robot_file))
    template = RunOptions(log_dir=folder, dry_run=True, quiet=True, ramp_in_min_s=0.3, allow_fast=True)
    with runs_on_a_simulated_clock(servos=True), VirtualBus.from_robot(robot) as vb:  # t0_utc on its clock
        assert run_trials(plan, folder, trials, template, vb.port, Console(quiet=True)) == 0
    p = dict(robot.ground.params)
    truth = dataclasses.replace(robot, ground=dataclasses.replace(
        robot.ground, params=MappingProxyType(p | {"mu_lateral": TRUE_RATIO * p["mu_forward"]})))
    takes = tmp_path / "takes"
    takes.mkdir()
    for k, row in enumerate(read_index(folder)):
        meta = json.loads((folder / row["run"] / "meta.json").read_text())
        g = meta["gait"]
        bl = predict(truth, g["D"], g["phi"], body=g["body"]).bl_per_cycle
        freq, cycles, lead = g["freq_hz"], meta["cycles"], 3.0
        local = timezone(datetime.fromisoformat(meta["start_time"]).utcoffset())
        start = (datetime.fromisoformat(meta["t0_utc"]) - timedelta(seconds=lead)).astimezone(local)
        (takes / f"Take {k:03d}.csv").write_bytes(walking_take(
            seconds=lead + cycles / freq + 2.0, walk_from_s=lead, walk_s=cycles / freq,
            speed_m_s=bl * robot.geometry.body_length_m * freq, rigid_body="hexapod", freq_hz=freq,
            take_name=f"Take {k:03d}", start_time=f"{start:%Y-%m-%d %I.%M.%S}.{start.microsecond // 1000:03d} {start:%p}"))
    assert main(["campaign", "analyze", str(folder), "--takes", str(takes)]) == 0
    capsys.readouterr()
    cycles = list(csv.DictReader(open(folder / "analysis" / "cycles.csv")))
    assert len(cycles) == 6 * 3
    assert main(["campaign", "fit-model", str(folder), "--bootstrap", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # the hexapod's BL/cycle moves only 1-3 % per 0.5 of ratio, and a take measures it to ~1e-3 BL
    assert out["fitted"] == pytest.approx(TRUE_RATIO, abs=0.05), out
    assert out["loto_rms_bl_after"] < 0.2 * out["loto_rms_bl_before"]
    overlay = out["overlay"]
    assert main(["campaign", "analyze", str(folder), "--takes", str(takes), "--ground", overlay,
                 "-o", str(tmp_path / "fitted")]) == 0
    rows = [r for r in csv.DictReader(open(tmp_path / "fitted" / "results.csv")) if r["kind"] == "trial"]
    for r in rows:
        assert float(r["predicted_bl"]) == pytest.approx(float(r["bl_mean"]), abs=0.005)


def test_fit_model_recovers_the_bellys_share_on_granular_ground(tmp_path, capsys):
    """The quadruped on poppy seeds: its file assumes no belly; trials made with a belly carrying
    30 % of the weight (plus noise) give that share back within the stated uncertainty."""
    data = yaml.safe_load((ROBOTS / "quadruped.yaml").read_text())
    data["ground"]["params"]["belly_load_fraction"] = 0.0
    robot_file = tmp_path / "quadruped.yaml"
    robot_file.write_text(yaml.safe_dump(data))
    gaits = [(0.75, 0.25, "rule"), (0.75, 0.5, "rule"), (0.6, 0.5, "rule"), (0.75, 0.25, "none")]
    folder = _synthetic_campaign(tmp_path, robot_file, truth_params={"belly_load_fraction": 0.3}, gaits=gaits,
                                 noise_bl=0.01)
    assert main(["campaign", "fit-model", str(folder), "--bootstrap", "60", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["parameter"] == "belly_load_fraction" and out["start"] == 0.0
    assert 0 < out["sd"] < 0.05
    assert abs(out["fitted"] - 0.3) <= 2 * out["sd"], out
    assert out["loto_rms_bl_after"] < 0.5 * out["loto_rms_bl_before"]
