"""What the model must reproduce (issue: geometric mechanics), on coarse grids."""

import dataclasses

import numpy as np
import pytest

from gaitrun.gaits import make_gait
from gaitrun.gaits.mechanics.connection import (
    band_integral,
    body_velocity,
    diagonal_lines,
    height_functions,
    local_connection,
)
from gaitrun.gaits.mechanics.gm_coordination import gm_coordination
from gaitrun.gaits.mechanics.integrate import compose, integrate, inverse
from gaitrun.gaits.mechanics.kinematics import Body
from gaitrun.gaits.mechanics.optimize import path_displacement, scan_phase_offsets, travel
from gaitrun.gaits.mechanics.predict import predict, stability
from gaitrun.robots import load_robot


@pytest.fixture(scope="module")
def robots():
    return {n: load_robot(n) for n in ("quadruped", "hexapod", "myriapod", "sidewinder")}


@pytest.fixture(scope="module")
def bodies(robots):
    return {n: Body.from_robot(r) for n, r in robots.items()}


def test_se2_integration_of_a_constant_twist_is_a_circle_arc():
    xi = np.tile([1.0, 0.0, 0.5], (100, 1))
    g = integrate(xi, 2 * np.pi / 100)  # unit speed, turning 0.5 rad per unit: angle pi
    assert g == pytest.approx([np.sin(np.pi) / 0.5, (1 - np.cos(np.pi)) / 0.5, np.pi])
    assert compose(g, inverse(g)) == pytest.approx([0, 0, 0], abs=1e-12)


@pytest.mark.parametrize("name", ["quadruped", "hexapod", "myriapod", "sidewinder"])
def test_zero_amplitudes_give_zero_displacement(bodies, name):
    still = dataclasses.replace(bodies[name], amp_shoulder=0.0, amp_body=0.0)
    res = path_displacement(still, 0.6, 0.3, 0.4, steps=64)
    assert res.displacement == pytest.approx([0, 0, 0], abs=1e-15)


@pytest.mark.parametrize("name, D, phi, phi0", [("quadruped", 0.75, 0.25, -2.0), ("hexapod", 0.5, 0.3, 1.0),
                                                ("myriapod", 0.5, 0.1, 2.5), ("hexapod", 0.6, 0.7, None)])
def test_mirror_symmetry_no_net_yaw(bodies, name, D, phi, phi0):
    """Half a cycle later every legged gait is its own mirror image (right = left + pi, body
    wave odd under phase + pi): the cycle is h * M(h), M = mirror, so the net yaw is zero and
    the lateral drift is exactly the second-order term that composition predicts."""
    b = bodies[name]
    steps, h = 128, 2 * np.pi / 128
    pc = (np.arange(steps) + 0.5) * h
    amp = 0.0 if phi0 is None else None
    xi = body_velocity(b, D, phi, pc, pc + (phi0 or 0.0), amp_body=amp).xi
    half = integrate(xi[: steps // 2], h)
    full = integrate(xi, h)
    mirrored = half * np.array([1, -1, -1])
    assert full[2] == pytest.approx(0.0, abs=1e-12)
    assert full == pytest.approx(compose(half, mirrored), abs=1e-12)
    assert abs(full[1]) <= abs(half[0] * half[2]) * 2.01 + abs(half[1]) * half[2] ** 2 + 1e-12


@pytest.mark.parametrize("name", ["hexapod", "quadruped", "sidewinder"])
def test_reversing_the_gait_reverses_the_motion(bodies, name):
    b = bodies[name]
    steps, h = 96, 2 * np.pi / 96
    pc = (np.arange(steps) + 0.5) * h
    fwd = body_velocity(b, 0.6, 0.3, pc, pc + 1.0).xi
    back = body_velocity(b, 0.6, 0.3, pc[::-1], pc[::-1] + 1.0, -1.0, -1.0).xi
    g, g_back = integrate(fwd, h), integrate(back, h)
    assert np.abs(g).max() > 1e-3
    assert compose(g, g_back) == pytest.approx([0, 0, 0], abs=1e-10)


def test_static_stability_findings(bodies):
    hexa, quad, myr = bodies["hexapod"], bodies["quadruped"], bodies["myriapod"]
    tripod, unstable = stability(hexa, 0.5, 0.5, 0.0, amp_body=0.0)
    assert tripod > 0.9 and not unstable
    assert stability(hexa, 0.5, 0.1, 0.0, amp_body=0.0) == (0.0, True)  # one side all in swing
    assert stability(quad, 0.5, 0.0, 0.0, amp_body=0.0) == (0.0, True)  # pace
    # Grows with the duty factor ...
    q = [stability(quad, D, 0.4, 0.0, amp_body=0.0)[0] for D in (0.5, 0.6, 0.75, 0.9)]
    assert q == sorted(q) and q[-1] > q[0] + 0.5
    # ... and with the number of legs.
    for D, phi in ((0.6, 0.5), (0.5, 0.6)):
        s = [stability(b, D, phi, 0.0, amp_body=0.0)[0] for b in (quad, hexa, myr)]
        assert s == sorted(s) and s[-1] > s[0]


def test_straight_back_speed_barely_depends_on_phi_for_the_myriapod(bodies):
    """Holds with equal load shares; with the default balanced loads the myriapod's BL/cycle
    varies more with Phi_lat (CV 0.12 at D = 0.5), see benchmarks/README.md."""
    bodies = {n: dataclasses.replace(b, normal_loads="equal") for n, b in bodies.items()}

    def variation(b, D):
        v = np.array([path_displacement(b, D, phi, 0.0, steps=240, amp_body=0.0).displacement[0]
                      for phi in np.arange(0.05, 1.0, 0.1)])
        return v.std() / v.mean()

    for D in (0.5, 0.75):
        myr = variation(bodies["myriapod"], D)
        assert myr < 0.06
        assert myr < 0.5 * variation(bodies["quadruped"], D)


@pytest.mark.parametrize("name, D, phi", [("hexapod", 0.5, 0.3), ("myriapod", 0.5, 0.1), ("quadruped", 0.75, 0.25)])
def test_gm_coordination_beats_a_straight_back(robots, name, D, phi):
    gm = predict(robots[name], D, phi, body="gm")
    straight = predict(robots[name], D, phi, body="none")
    assert gm.converged and straight.converged
    assert gm.bl_per_cycle > 1.2 * straight.bl_per_cycle


def test_gm_offset_is_the_best_of_its_scan(robots, bodies):
    phi0 = gm_coordination(robots["hexapod"], 0.5, 0.3).phase_offset
    assert -np.pi < phi0 <= np.pi
    b = bodies["hexapod"]
    best = path_displacement(b, 0.5, 0.3, phi0).displacement[0]
    others = [path_displacement(b, 0.5, 0.3, phi0 + d).displacement[0] for d in (-0.3, -0.1, 0.1, 0.3, 2.0)]
    assert best >= max(others) - 1e-9


def test_make_gait_gm_uses_the_model(robots):
    g = make_gait(robots["hexapod"], D=0.5, phi=0.3, coordination=gm_coordination(robots["hexapod"], 0.5, 0.3))
    assert g.phase_offset == pytest.approx(gm_coordination(robots["hexapod"], 0.5, 0.3).phase_offset)
    assert "gm" in g.describe()["phase_offset_source"] and g.describe()["body"] == "gm"


def test_torus_stokes_check(bodies):
    """Line integral of A along phase_b = phase_c + phi_0 minus that along phi_0' equals the
    height function integrated over the band between the lines (docs/conventions.md)."""
    b, n = bodies["myriapod"], 48
    conn = local_connection(b, 0.5, 0.2, n)
    H = height_functions(conn)
    lines = diagonal_lines(conn.A.sum(axis=-1)).sum(axis=1) * (2 * np.pi / n)  # A . (1, 1)
    for k0, k1 in ((0, 12), (6, 24), (30, 47)):
        band = band_integral(H, k0, k1)
        assert lines[k0, 0] - lines[k1, 0] == pytest.approx(band[0], rel=0.04)
        assert lines[k0, 2] - lines[k1, 2] == pytest.approx(band[2], rel=0.04, abs=1e-3)


def test_scan_matches_exact_path_integration_at_its_lines(bodies):
    b = bodies["hexapod"]
    scan = scan_phase_offsets(b, 0.5, 0.3, m=32)
    top = np.abs(scan.displacement[:, 0]).max()
    for k in (0, 5, 13, 22):  # 32 points per line against 480 steps: within 5 % of the best line's travel
        exact = path_displacement(b, 0.5, 0.3, scan.phase_offsets[k], steps=480)
        assert scan.displacement[k, 0] == pytest.approx(exact.displacement[0], abs=0.05 * top)


def test_gm_goes_straight_within_its_yaw_tolerance(bodies):
    """The sidewinder's unconstrained optimum turns (0.45 rad/cycle at Phi = 0.2 before this rule);
    gm keeps to offsets turning at most YAW_TOLERANCE, and says when none does."""
    from gaitrun.gaits.mechanics.optimize import YAW_TOLERANCE, optimal_phase_offset

    b = bodies["sidewinder"]
    for phi in (0.1, 0.2, 0.8):
        opt = optimal_phase_offset(b, 0.5, phi)
        assert opt.straight and abs(opt.yaw_per_cycle) <= YAW_TOLERANCE
        assert travel(b, opt.path.displacement) > 0.1 * b.body_length  # and it moves
        # it is the best straight line of its own scan (within the refinement's gain)
        ok = np.abs(opt.scan.displacement[:, 2]) <= YAW_TOLERANCE
        assert travel(b, opt.path.displacement) >= travel(b, opt.scan.displacement[ok]).max() * 0.98
    none = optimal_phase_offset(b, 0.5, 0.2, yaw_tolerance=0.0)  # nothing turns exactly 0
    assert not none.straight and "the straightest one is used" in none.source
    scan_yaw = np.abs(none.scan.displacement[:, 2]).min()
    assert abs(none.yaw_per_cycle) <= scan_yaw + 1e-9


def test_sidewinder_amplitude_uses_the_real_spatial_frequency(robots):
    g = make_gait(robots["sidewinder"], 0.5, 0.8)  # spatial frequency 1 - 0.8 = 0.2
    assert g.amp_body_deg == pytest.approx(np.degrees(5.6 * 0.2))
    assert g.notes and g.notes[0].startswith("aliased")
    from gaitrun.errors import GaitError

    with pytest.raises(GaitError, match=r"lateral1 would reach -112.3..112.3 deg, beyond its limits -100..100"):
        make_gait(robots["sidewinder"], 0.5, 0.35)  # 5.6 x 0.35 rad = 112 deg
    clamped = make_gait(robots["sidewinder"], 0.5, 0.35, allow_clamp=True)
    assert clamped.notes[0].startswith("clamped: lateral1") and np.abs(clamped.angles(np.linspace(0, 6, 50))).max() <= 100


def test_a_path_and_its_stability_are_solved_once_then_kept(robots, monkeypatch):
    """path_displacement without a scan's start and stability are kept per key (the frozen Body's every
    field, D, phi, phi_0, steps, amplitude): asked again they are not solved again and are the same to
    the bit as a fresh solve; another body (a ground parameter changed) is another key."""
    from gaitrun.gaits.mechanics import optimize
    from gaitrun.gaits.mechanics import predict as predict_module
    from gaitrun.gaits.mechanics.gm_coordination import gait_body
    from gaitrun.robots.ground_overlay import with_ground_params

    robot = robots["hexapod"]
    body = gait_body(robot, 0.3)
    first, frac = path_displacement(body, 0.5, 0.3, 0.7), stability(body, 0.5, 0.3, 0.7)
    fresh = optimize._path(body, 0.5, 0.3, 0.7, optimize.PATH_STEPS, None, 0.0, None)
    assert np.array_equal(first.displacement, fresh.displacement) and not first.displacement.flags.writeable

    def no_solve(*args, **kwargs):
        raise AssertionError("solved again")

    with monkeypatch.context() as patch:
        patch.setattr(optimize, "body_velocity", no_solve)
        patch.setattr(predict_module, "kinematics", no_solve)
        assert path_displacement(body, 0.5, 0.3, 0.7) is first and stability(body, 0.5, 0.3, 0.7) == frac
        name, value = next(iter(robot.ground.params.items()))
        other = gait_body(with_ground_params(robot, {name: 2 * float(value)}), 0.3)
        with pytest.raises(AssertionError, match="solved again"):
            path_displacement(other, 0.5, 0.3, 0.7)
