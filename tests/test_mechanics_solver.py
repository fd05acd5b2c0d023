"""Ground laws and the batched balance solver against hand-derived answers."""

import numpy as np
import pytest
from scipy.optimize import root

from gaitrun.gaits.mechanics.ground import ContactLaw, contact_law, dissipation, force_components, rft_alpha
from gaitrun.gaits.mechanics.solver import solve
from gaitrun.robots import load_robot

POPPY = dict(load_robot("quadruped").ground.params)


def law(k, axis_yaw=0.0, kn=None, kb=None):
    """A ContactLaw for one batch row: k per contact (isotropic unless kn/kb given)."""
    k = np.atleast_2d(np.asarray(k, dtype=float))
    kn = k if kn is None else np.atleast_2d(np.asarray(kn, dtype=float))
    kb = k if kb is None else np.atleast_2d(np.asarray(kb, dtype=float))
    yaw = np.broadcast_to(axis_yaw, k.shape)
    axis = np.stack((np.cos(yaw), np.sin(yaw)), axis=-1)
    return ContactLaw(k, kb, kn, axis, bool(np.array_equal(k, kn) and np.array_equal(k, kb)))


def batch(*rows):
    return np.array(rows, dtype=float)[None]


# -- ground laws ---------------------------------------------------------------------------

def test_rft_coefficient_form_symmetry_and_hand_values():
    c = POPPY
    # A level plate pushed straight down feels no horizontal stress (the cos-form of the C terms).
    ax, az = rft_alpha(0.0, np.pi / 2, c)
    assert ax == pytest.approx(0.0, abs=1e-15)
    assert az == pytest.approx(0.051 + 0.047 + 0.083 + 0.053 + 0.020)
    # A vertical plate moved horizontally: C01 - C11 - C-11 (cos(pi) = -1 on the m = +-1 terms).
    ax, az = rft_alpha(np.pi / 2, 0.0, c)
    assert ax == pytest.approx(0.057 + 0.026 - 0.0)
    assert az == pytest.approx(0.051 - 0.047)
    # A level plate dragged horizontally: C01 + C11 + C-11; and D10 sin(2 beta) at beta = pi/4.
    assert rft_alpha(0.0, 0.0, c)[0] == pytest.approx(0.057 - 0.026 + 0.0)
    ax45 = 0.057 * 1 + (-0.026) * np.cos(np.pi / 2) + 0.0 * np.cos(-np.pi / 2) + 0.025 * 1
    assert rft_alpha(np.pi / 4, 0.0, c)[0] == pytest.approx(ax45)


@pytest.mark.parametrize("box", [None, (0.2, 0.45)])
def test_force_law_magnitudes_gradient_and_jacobian(box):
    kf, kb, kn = 0.3, 0.5, 0.6
    t = np.array([np.cos(0.4), np.sin(0.4)])
    ct, cn = box or (0.0, 0.0)
    extra = {} if box is None else {"ct": ct, "cn": cn}
    args = lambda v, eps=0.0: (kf, kb, kn, t[0], t[1], v[0], v[1], eps)  # noqa: E731
    # Sliding along the axis forward/backward and across: |F| = that coefficient (+ the box term's).
    for v, k in ((t, kf + ct), (-t, kb + ct), (np.array([-t[1], t[0]]), kn + cn)):
        # (a tiny eps: with a box term rounding across the axis would otherwise pick a corner)
        fx, fy = force_components(*args(2.7 * v, 1e-9), jacobian=False, **extra)
        assert np.hypot(fx, fy) == pytest.approx(k)
        assert fx * v[0] + fy * v[1] < 0  # dissipative
    # F = -dP/dv and dF/dv by finite differences (regularised, eps > 0).
    v, eps, h = np.array([0.013, -0.021]), 0.004, 1e-7
    out = force_components(*args(v, eps), **extra)
    for i in range(2):
        dv = np.zeros(2)
        dv[i] = h
        dp = (dissipation(*args(v + dv, eps), **extra) - dissipation(*args(v - dv, eps), **extra)) / (2 * h)
        assert out[i] == pytest.approx(-dp, rel=1e-6)
        fp = np.array(force_components(*args(v + dv, eps), jacobian=False, **extra))
        fm = np.array(force_components(*args(v - dv, eps), jacobian=False, **extra))
        col = (fp - fm) / (2 * h)
        jac = np.array(out[2:]).reshape(2, 2)
        assert jac[:, i] == pytest.approx(col, rel=1e-5)


# -- solver: known answers ------------------------------------------------------------------

@pytest.mark.parametrize("anisotropic", [False, True])
def test_symmetric_body_balances_at_rest(anisotropic):
    """Two feet either side of the body splaying outwards: their forces cancel, xi = 0."""
    r = batch((0.0, 0.1), (0.0, -0.1))
    w = batch((0.0, 0.02), (0.0, -0.02))
    ground = law([1.0, 1.0], kn=[2.0, 2.0]) if anisotropic else law([1.0, 1.0])
    sol = solve(r, w, ground)
    assert sol.all_converged
    assert sol.xi[0] == pytest.approx([0, 0, 0], abs=1e-12)


@pytest.mark.parametrize("anisotropic", [False, True])
def test_contact_pair_that_can_both_stick(anisotropic):
    """Feet at (0, +-b); the left one is swept back at u, the right one is still. Hand result:
    both stick, so the body turns about the right foot: xi = (u/2, 0, -u/(2b))."""
    b, u = 0.1, 0.03
    r = batch((0.0, b), (0.0, -b))
    w = batch((-u, 0.0), (0.0, 0.0))
    ground = law([1.0, 1.0], kn=[3.0, 3.0]) if anisotropic else law([1.0, 1.0])
    sol = solve(r, w, ground)
    assert sol.all_converged
    # Regularisation (eps = 1e-3 of the shape speed) lets sticking feet creep by O(eps).
    assert sol.xi[0] == pytest.approx([u / 2, 0.0, -u / (2 * b)], abs=2e-3 * u / b)


def test_stronger_foot_sticks_weaker_slides():
    """Feet at (0, +-b), the left (k = 2) swept outwards at u, the right (k = 1) still: the left
    sticks (2 > 1), the body moves sideways at -u and drags the right foot: xi = (0, -u, 0)."""
    u = 0.02
    r = batch((0.0, 0.1), (0.0, -0.1))
    w = batch((0.0, u), (0.0, 0.0))
    sol = solve(r, w, law([2.0, 1.0]))
    assert sol.all_converged
    assert sol.xi[0] == pytest.approx([0.0, -u, 0.0], abs=2e-3 * u)


def _robot_batch(name="myriapod", n=64, D=0.5, phi=0.3, seed=1):
    from gaitrun.gaits.mechanics.ground import contact_law
    from gaitrun.gaits.mechanics.kinematics import Body, kinematics

    rng = np.random.default_rng(seed)
    body = Body.from_robot(load_robot(name))
    kin = kinematics(body, D, phi, rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n))
    return kin, contact_law(body, kin)


@pytest.mark.parametrize("name", ["myriapod", "quadruped", "sidewinder"])
def test_rate_independence_scaling(name):
    kin, ground = _robot_batch(name)
    w = kin.shape_velocity(1.0, 0.7)
    base = solve(kin.r, w, ground)
    for lam in (0.05, 3.7):
        scaled = solve(kin.r, lam * w, ground)
        assert base.all_converged and scaled.all_converged
        assert scaled.xi == pytest.approx(lam * base.xi, rel=1e-6, abs=1e-9 * lam * np.abs(base.xi).max())
    # Symmetric friction: reversing the shape velocity reverses the body velocity.
    back = solve(kin.r, -w, ground)
    assert back.xi == pytest.approx(-base.xi, rel=1e-6, abs=1e-9 * np.abs(base.xi).max())


def test_batched_solver_agrees_with_scipy_root_per_shape():
    kin, ground = _robot_batch("hexapod", n=12)
    w = kin.shape_velocity(1.0, 1.0)
    sol = solve(kin.r, w, ground)
    assert sol.all_converged
    from gaitrun.gaits.mechanics.solver import _Problem

    p = _Problem.build(kin.r, w, ground)
    eps = 1e-3 * p.speed
    start = p.viscous()
    for i in range(12):
        sub = p.rows(np.array([i]))

        def f(x, sub=sub, i=i):
            g, jac = sub.residual(x[None], eps[i:i + 1])
            return g[0], jac[0]

        ref = root(f, start[i], jac=True, method="lm", options={"xtol": 1e-13, "ftol": 1e-15})
        assert np.abs(f(ref.x)[0]).max() < 1e-8 * sub.scale[0]
        assert sol.xi[i] == pytest.approx(ref.x, rel=1e-5, abs=1e-8)


def test_unconverged_rows_are_reported_not_hidden():
    kin, ground = _robot_batch("myriapod")
    w = kin.shape_velocity(1.0, 1.0)
    rushed = solve(kin.r, w, ground, newton_iter=1, irls_iter=1)
    assert not rushed.all_converged
    assert (rushed.residual[~rushed.converged] > 1e-9).all()
    assert "not converged" in rushed.report()


def test_no_contact_gives_zero_velocity():
    r = batch((0.1, 0.1), (0.0, -0.1))
    w = batch((0.01, 0.0), (0.0, 0.02))
    sol = solve(r, w, law([0.0, 0.0]))
    assert sol.contacts[0] == 0
    assert sol.xi[0] == pytest.approx([0, 0, 0])


def test_balance_is_the_minimum_of_the_dissipation():
    """Anisotropic law: the solution minimises the convex total dissipation (perturbations raise it)."""
    from gaitrun.gaits.mechanics.solver import _Problem

    kin, ground = _robot_batch("hexapod", n=16)
    w = kin.shape_velocity(1.0, 1.0)
    sol = solve(kin.r, w, ground)
    p = _Problem.build(kin.r, w, ground)
    eps = 1e-3 * p.speed
    base = p.objective(sol.xi, eps)
    rng = np.random.default_rng(5)
    for _ in range(5):
        d = rng.normal(size=sol.xi.shape) * 1e-3 * p.speed[:, None]
        assert (p.objective(sol.xi + d, eps) >= base - 1e-15 * np.abs(base)).all()


def test_groups_of_feet_sliding_against_each_other_converge():
    """Myriapod D = 0.45, Phi = 0.25: half the stance feet move forward, half back (a nearly
    flat balance, where a plain Newton iteration stalled); all shapes must converge."""
    from gaitrun.gaits.mechanics.connection import body_velocity, shape_grid
    from gaitrun.gaits.mechanics.kinematics import Body

    pc, pb = shape_grid(24)
    sol = body_velocity(Body.from_robot(load_robot("myriapod")), 0.45, 0.25, pc.ravel(), pb.ravel())
    assert sol.all_converged and np.isfinite(sol.xi).all()


def test_every_ground_model_has_a_law_reading_only_its_declared_parameters():
    import dataclasses

    from gaitrun.gaits.mechanics.ground import LAWS, contact_law
    from gaitrun.gaits.mechanics.kinematics import Body, kinematics
    from gaitrun.robots import GroundModel

    assert set(LAWS) == set(GroundModel)

    class Recording(dict):
        read: set = set()

        def __getitem__(self, key):
            Recording.read.add(key)
            return super().__getitem__(key)

    for name, model in (("sidewinder", GroundModel.ISOTROPIC_COULOMB), ("hexapod", GroundModel.ANISOTROPIC_COULOMB),
                        ("quadruped", GroundModel.GRANULAR_RFT)):
        body = Body.from_robot(load_robot(name))
        assert body.ground_model is model
        Recording.read = set()
        body = dataclasses.replace(body, ground_params=Recording(body.ground_params))
        contact_law(body, kinematics(body, 0.5, 0.3, np.zeros(2), np.zeros(2)))
        assert Recording.read == set(model.params), name


@pytest.mark.parametrize("name", ["hexapod", "myriapod", "quadruped", "sidewinder"])
def test_newton_never_climbs_the_dissipation(name):
    """Each Newton iteration either descends the (convex) total dissipation or, near the minimum,
    stays within rounding of it: a step down and a step back up, each accepted on its own terms,
    would be a 2-cycle that never converges. Checked iteration by iteration from the warm-up's end."""
    from gaitrun.gaits.mechanics.kinematics import Body, kinematics
    from gaitrun.gaits.mechanics.solver import _newton, _Problem

    rng = np.random.default_rng(1)
    body = Body.from_robot(load_robot(name))
    kin = kinematics(body, 0.5, 0.3, rng.uniform(0, 2 * np.pi, 200), rng.uniform(0, 2 * np.pi, 200))
    ground = contact_law(body, kin)
    p = _Problem.build(kin.r, kin.shape_velocity(1.0, 1.0), ground)
    speed = np.where(p.speed > 0, p.speed, 1.0)
    x, _, _ = _newton(p, p.viscous(), 1e-2 * speed, 1e-6, 12)
    eps = 1e-3 * speed
    o = p.objective(x, eps)
    for _ in range(30):
        x, res, _ = _newton(p, x.copy(), eps, 1e-9, 1)
        o_new = p.objective(x, eps)
        assert (o_new <= o + 1e-12 * np.abs(o)).all()
        o = o_new
    assert (res <= 1e-9).all()  # and 30 iterations from the warm-up's end are enough for every shape


def test_a_two_contact_pivot_converges_without_the_fallback():
    """Hexapod, two stance feet, one sliding and one nearly stuck (the pivot): from the warm-up's end
    Newton alone converges (it once oscillated between two points, each step accepted, for ever)."""
    from gaitrun.gaits.mechanics.kinematics import Body, kinematics
    from gaitrun.gaits.mechanics.solver import PASS_ITER, _newton, _Problem

    rng = np.random.default_rng(1)
    pc, pb = rng.uniform(0, 2 * np.pi, 200), rng.uniform(0, 2 * np.pi, 200)
    body = Body.from_robot(load_robot("hexapod"))
    kin = kinematics(body, 0.5, 0.3, pc[164:165], pb[164:165])
    p = _Problem.build(kin.r, kin.shape_velocity(1.0, 1.0), contact_law(body, kin))
    assert p.contacts[0] == 2
    x, _, _ = _newton(p, p.viscous(), 1e-2 * p.speed, 1e-6, 12)
    _, res, iterations = _newton(p, x, 1e-3 * p.speed, 1e-9, PASS_ITER)
    assert res[0] <= 1e-9 and iterations < PASS_ITER
