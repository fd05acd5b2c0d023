"""gm as the optimum over body coordination (issue 23): the straight back is a candidate, every
straight gait of the scan is found, mirror-image optima are broken by a stated rule, and a
prediction is for the robot in the file (no body joints: no body wave; coupled pairs at
D != 0.5: an idealised model, said so)."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gaitrun.cli import main
from gaitrun.gaits.gait import make_gait
from gaitrun.gaits.mechanics.gm_coordination import body_optimum, gait_body, gm_coordination
from gaitrun.gaits.mechanics.maps import compute_map
from gaitrun.gaits.mechanics.optimize import (
    YAW_TOLERANCE,
    offsets_displacement,
    optimal_phase_offset,
    path_displacement,
    travel,
)
from gaitrun.gaits.mechanics.predict import predict
from gaitrun.robots import load_robot

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def test_sidewinder_straight_gait_found_anywhere_in_the_scan():
    """The issue's case: the old fallback refined only the best scan line's neighbours and turned
    -0.096 rad/cycle though 56 of 192 offsets go straight. gm must find the best of them: checked
    against an independent brute-force search over 192 exact offsets."""
    robot = load_robot("sidewinder")
    D, phi = 0.75, 0.428571
    p = predict(robot, D, phi, body="gm")
    assert abs(p.yaw_per_cycle) <= YAW_TOLERANCE
    assert not any("straightest" in n for n in p.notes)
    b = gait_body(robot, phi)
    offsets = np.arange(192) * (2 * math.pi / 192)
    disp, _ = offsets_displacement(b, D, phi, offsets)
    ok = np.abs(disp[:, 2]) <= YAW_TOLERANCE
    assert ok.sum() > 40  # the scan holds many straight gaits
    best = travel(b, disp[ok]).max() / b.body_length
    assert p.bl_per_cycle >= best - 1e-6


def test_gm_is_never_worse_than_a_straight_back():
    """The issue's case: gm gave -0.154 BL/cycle where a straight back gives +0.080."""
    robot = load_robot("myriapod")
    gm = predict(robot, 0.95, 0.095, body="gm")
    none = predict(robot, 0.95, 0.095, body="none")
    assert none.bl_per_cycle > 0.05
    assert gm.bl_per_cycle == pytest.approx(none.bl_per_cycle, abs=1e-12)
    assert gm.body == "gm" and gm.phase_offset is None
    assert "no undulation" in gm.phase_offset_source and any("no undulation" in n for n in gm.notes)
    # the gait it hands to a run has no body wave
    c = gm_coordination(robot, 0.95, 0.095)
    assert not c.undulating
    g = make_gait(robot, 0.95, 0.095, c, ideal_legs=True)
    assert g.amp_body_deg == 0.0
    assert all(lo == hi == 0.0 for n, (lo, hi) in g.joint_ranges().items() if n.startswith("body"))
    # and where undulation pays, gm still undulates
    und = predict(robot, 0.5, 0.1, body="gm")
    assert und.phase_offset is not None and und.bl_per_cycle > none.bl_per_cycle


def test_mirror_image_optima_broken_by_the_stated_rule():
    """The sidewinder's gaits phi_0 and phi_0 + pi are mirror images (an independent fact from
    the model: same x, y and yaw negated); gm reports the one with phi_0 in [-pi/2, pi/2), to the bit."""
    robot = load_robot("sidewinder")
    b = gait_body(robot, 0.2)
    disp, _ = offsets_displacement(b, 0.5, 0.2, np.array([0.4, 0.4 + math.pi]))
    assert disp[1] == pytest.approx(disp[0] * np.array([1, -1, -1]), abs=1e-9)
    for D, phi in ((0.5, 0.2), (0.6, 0.3), (0.75, 0.428571)):
        body = gait_body(robot, phi)
        a = optimal_phase_offset(body, D, phi)
        assert -math.pi / 2 <= a.phase_offset < math.pi / 2
        b2 = optimal_phase_offset(body, D, phi)  # recomputed, not cached: the same bits
        assert a.phase_offset == b2.phase_offset and np.array_equal(a.path.displacement, b2.path.displacement)


def test_map_cells_gm_at_least_straight_and_reproducible():
    """gm >= straight in every cell; the coupled hexapod's D != 0.5 cells are marked idealised; a
    map computed with 2 workers equals the serial one to the bit."""
    robot = load_robot("hexapod")
    one = compute_map(robot, n=2, jobs=1, d_range=(0.5, 0.95))
    two = compute_map(robot, n=2, jobs=2, d_range=(0.5, 0.95))
    assert (one.bl_gm >= one.bl_straight).all()
    assert list(one.rows()) == list(two.rows())
    assert one.idealised.tolist() == [[False, False], [True, True]]
    assert any("idealised" in n for n in one.notes())


def test_robot_without_body_joints_has_no_body_wave(tmp_path):
    """The issue's stiff hexapod: without body joints gm (or rule) predicts the straight back's
    number, which is the shipped hexapod's straight back (same legs, same ground)."""
    data = yaml.safe_load((ROBOTS / "hexapod.yaml").read_text())
    data["name"] = "stiffhex"
    data["joints"] = [j for j in data["joints"] if not j["name"].startswith("body")]
    path = tmp_path / "stiffhex.yaml"
    path.write_text(yaml.safe_dump(data))
    stiff = load_robot(str(path))
    straight = predict(load_robot("hexapod"), 0.5, 0.3, body="none").bl_per_cycle
    for mode in ("gm", "rule"):
        p = predict(stiff, 0.5, 0.3, body=mode)
        assert p.bl_per_cycle == pytest.approx(straight, rel=1e-9), mode
        assert p.phase_offset is None and any("no body joints" in n for n in p.notes)
    assert predict(load_robot("hexapod"), 0.5, 0.3, body="gm").bl_per_cycle > 1.5 * straight


def test_coupled_robot_off_half_duty_is_labelled_idealised():
    robot = load_robot("myriapod")
    assert any(n.startswith("idealised model") for n in predict(robot, 0.6, 0.3, body="none").notes)
    assert not any(n.startswith("idealised model") for n in predict(robot, 0.5, 0.3, body="none").notes)
    assert not any(n.startswith("idealised model") for n in predict(load_robot("quadruped"), 0.6, 0.3,
                                                                          body="none").notes)


@pytest.mark.parametrize("name", ["quadruped", "hexapod", "myriapod", "sidewinder"])
def test_default_mode_near_the_optimum_or_said(name):
    """Each shipped robot's default walks within 5 % of gm at its default gait, or its prediction
    says the rule is far from the optimum (the quadruped: its rule walks 14 % less)."""
    robot = load_robot(name)
    default = predict(robot)
    gm = predict(robot, body="gm")
    far = any("far from the optimum" in n for n in default.notes)
    assert far == (default.bl_per_cycle < 0.95 * gm.bl_per_cycle)
    assert far == (name == "quadruped")


def test_a_prediction_without_notes_has_the_same_numbers_and_costs_no_gm_optimum():
    """The campaign's model curves keep only the numbers: ``notes=False`` skips the rule-gap note,
    whose gm optimum is the most costly part of a rule gait's prediction."""
    robot = load_robot("quadruped")
    body_optimum.cache_clear()
    bare = predict(robot, body="rule", notes=False)
    assert body_optimum.cache_info().misses == 0 and bare.notes == ()
    full = predict(robot, body="rule")
    assert body_optimum.cache_info().misses == 1 and any("far from the optimum" in n for n in full.notes)
    assert bare.as_json() | {"notes": []} == full.as_json() | {"notes": []}


def test_rule_far_from_optimum_is_said(capsys):
    assert main(["predict", "quadruped", "--body", "rule", "--json"]) == 0
    import json
    notes = json.loads(capsys.readouterr().out)["notes"]
    far = [n for n in notes if "far from the optimum" in n]
    robot = load_robot("quadruped")
    rule, gm = (predict(robot, body=b).bl_per_cycle for b in ("rule", "gm"))
    assert rule < 0.95 * gm
    assert far and f"{rule:.3f}" in far[0] and f"{gm:.3f}" in far[0]
    assert main(["show", "quadruped", "--body", "rule"]) == 0
    assert "far from the optimum" in " ".join(capsys.readouterr().out.split())
    assert main(["predict", "hexapod", "--body", "rule", "--json"]) == 0  # rule within 5 % of gm
    assert not any("far from" in n for n in json.loads(capsys.readouterr().out)["notes"])


def test_gm_scores_the_straight_back_with_the_same_path_integral():
    """The straight back gm compares against is the same exact path integral predict uses."""
    b = gait_body(load_robot("myriapod"), 0.095)
    opt = body_optimum(b, 0.95, 0.095)
    ref = path_displacement(b, 0.95, 0.095, 0.0, amp_body=0.0)
    assert np.array_equal(opt.straight_back.displacement, ref.displacement)


def test_run_banner_says_the_rule_is_far(tmp_path, capsys, simulated_runs):
    """A dry run of the quadruped's default rule gait warns before it starts (the model: gm 14 % faster)."""
    assert main(["run", "quadruped", "--body", "rule", "--dry-run", "--cycles", "1", "--rate", "50", "--yes",
                 "--allow-fast", "--log-dir", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "rule is far from the optimum" in " ".join(cap.err.split())  # a warning, with the banner's start
    assert "body=rule" in cap.out


def test_bad_ground_overlay_is_one_line(tmp_path, capsys):
    assert main(["predict", "hexapod", "--ground", str(tmp_path / "missing.yaml")]) != 0
    err = capsys.readouterr().err.strip()
    assert "no such file" in err and "fit-model" in err and len(err.splitlines()) == 1
    bad = tmp_path / "bad.ground.yaml"
    bad.write_text("ground: [1, 2]\n")
    assert main(["map", "hexapod", "--grid", "2", "--ground", str(bad), "-o", str(tmp_path)]) != 0
    err = capsys.readouterr().err.strip()
    assert "expected a 'ground:' section" in err and "Traceback" not in err
