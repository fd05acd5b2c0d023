"""The batched balance solver against a straightforward per-shape reference, and its speed-ups
(warm starts, the factored kinematics, the pairwise SE(2) product) against the plain computations.

The reference balance is written here from the force law by x, y components
(``ground.force_components``, ``ground.dissipation``): sum F and sum r x F over the stance contacts
of one shape, found from rest by scipy (minimising the convex dissipation, then root on the
balance); it shares nothing with the solver's kernel (its per-contact planes, the B^T M B assembly,
the closed-form 3 x 3 solves, the starts, the Newton loop). With two or more contacts the
regularised balance has one solution (the dissipation is strictly convex in xi).
"""

import numpy as np
import pytest
from scipy.optimize import minimize, root

from gaitrun.gaits.mechanics.connection import shape_grid, torus_interpolate
from gaitrun.gaits.mechanics.ground import ContactLaw, contact_law, dissipation, force_components
from gaitrun.gaits.mechanics.integrate import compose, integrate, se2_exp
from gaitrun.gaits.mechanics.kinematics import Body, kinematics
from gaitrun.gaits.mechanics.solver import solve
from gaitrun.robots import load_robot

EPS_REL = 1e-3  # the solver's default regularisation, relative to each shape's RMS contact speed
AGREE = 1e-6  # |xi - xi_ref| / max |xi_ref| over the batch


def _active(law: ContactLaw, i: int) -> np.ndarray:
    on = (law.k_forward[i] > 0) | (law.k_backward[i] > 0) | (law.k_n[i] > 0)
    if law.c_t is not None:
        on |= (law.c_t[i] > 0) | (law.c_n[i] > 0)
    return on


def reference_balance(r, w, law: ContactLaw, i: int):
    """xi of shape i, from rest: scipy.optimize.minimize (BFGS) of the total dissipation sum_k P_k
    (convex; its gradient is minus the balance), polished by scipy.optimize.root on sum F = 0,
    sum r x F = 0; eps as the solver's. Returns xi and the balance residual relative to the forces."""
    on = _active(law, i)
    rx, ry, wx, wy = r[i, on, 0], r[i, on, 1], w[i, on, 0], w[i, on, 1]
    speed = np.sqrt(np.mean(wx ** 2 + wy ** 2))
    eps = EPS_REL * (speed if speed > 0 else 1.0)
    box = {} if law.c_t is None else {"ct": law.c_t[i, on], "cn": law.c_n[i, on]}
    coeffs = (law.k_forward[i, on], law.k_backward[i, on], law.k_n[i, on], law.axis[i, on, 0], law.axis[i, on, 1])

    def velocity(x):
        return wx + x[0] - x[2] * ry, wy + x[1] + x[2] * rx

    def balance(x):
        fx, fy = force_components(*coeffs, *velocity(x), eps, False, **box)
        return np.array([fx.sum(), fy.sum(), (rx * fy - ry * fx).sum()])

    scale = (np.maximum(law.k_forward[i], law.k_backward[i]).sum() + law.k_n[i].sum()
             + (0.0 if law.c_t is None else (law.c_t[i] + law.c_n[i]).sum()))
    total = minimize(lambda x: dissipation(*coeffs, *velocity(x), eps, **box).sum() / scale, np.zeros(3),
                     jac=lambda x: -balance(x) / scale, method="BFGS", options={"gtol": 1e-12, "maxiter": 2000})
    sol = root(balance, total.x, method="hybr", options={"xtol": 1e-14})
    return sol.x, np.abs(balance(sol.x)).max() / scale


def robot_batch(name, n, seed, D=0.6, phi=0.3):
    rng = np.random.default_rng(seed)
    body = Body.from_robot(load_robot(name))
    kin = kinematics(body, D, phi, rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n))
    return kin.r, kin.shape_velocity(rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)), contact_law(body, kin)


def random_batch(n, k, seed):
    """Random contacts with unequal forward/backward/lateral friction (the sign-dependent branch)."""
    rng = np.random.default_rng(seed)
    r = rng.normal(scale=0.15, size=(n, k, 2))
    w = rng.normal(scale=0.05, size=(n, k, 2))
    on = rng.random((n, k)) < 0.7
    on[:, :2] = True  # at least two contacts: one contact leaves the rotation about it free
    load = np.where(on, rng.uniform(0.2, 2.0, (n, k)), 0.0)
    yaw = rng.uniform(-np.pi, np.pi, (n, k))
    law = ContactLaw(0.3 * load, 0.6 * load, 0.9 * load, np.stack((np.cos(yaw), np.sin(yaw)), -1), False)
    return r, w, law


def check_against_reference(r, w, law):
    sol = solve(r, w, law)
    assert sol.all_converged
    refs, rows = [], [i for i in range(r.shape[0]) if _active(law, i).sum() >= 2]
    assert len(rows) >= r.shape[0] // 2
    for i in rows:
        ref, res = reference_balance(r, w, law, i)
        assert res < 1e-9, f"reference did not converge on shape {i}"
        refs.append(ref)
    refs = np.array(refs)
    assert np.abs(sol.xi[rows] - refs).max() <= AGREE * np.abs(refs).max()


@pytest.mark.parametrize("name, seed", [("hexapod", 3), ("myriapod", 4), ("quadruped", 5), ("sidewinder", 6)])
def test_solver_matches_per_shape_root_on_random_robot_shapes(name, seed):
    """Every ground model: anisotropic Coulomb (Newton), granular RFT (box terms), isotropic (IRLS)."""
    check_against_reference(*robot_batch(name, 40, seed))


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_solver_matches_per_shape_root_with_asymmetric_friction(seed):
    check_against_reference(*random_batch(30, 9, seed))


@pytest.mark.parametrize("name", ["myriapod", "quadruped"])
def test_a_start_near_the_answer_gives_the_same_answers(name):
    r, w, law = robot_batch(name, 200, 21)
    cold = solve(r, w, law)
    rng = np.random.default_rng(2)
    guess = cold.xi + 0.2 * np.abs(cold.xi).max(axis=0) * rng.normal(size=cold.xi.shape)
    warm = solve(r, w, law, start=guess)
    assert cold.all_converged and warm.all_converged
    two = cold.contacts >= 2
    assert np.abs(warm.xi[two] - cold.xi[two]).max() <= AGREE * np.abs(cold.xi).max()
    # one contact: the rotation about it is free; both take the minimum-norm (viscous) answer
    assert np.array_equal(warm.xi[~two], cold.xi[~two])


def test_a_bad_start_still_converges():
    r, w, law = robot_batch("hexapod", 100, 22)
    cold = solve(r, w, law)
    warm = solve(r, w, law, start=np.full((100, 3), 5.0))  # far off: rows restart from the viscous answer
    assert warm.all_converged
    assert np.abs(warm.xi - cold.xi).max() <= AGREE * np.abs(cold.xi).max()


def test_torus_interpolation_is_exact_at_nodes_and_bilinear_between_them():
    n = 12
    pc, pb = shape_grid(n)
    h = 2 * np.pi / n
    values = np.stack((np.cos(pc) * np.sin(pb), np.ones_like(pc)), -1)
    assert torus_interpolate(values, pc.ravel(), pb.ravel()) == pytest.approx(values.reshape(-1, 2), abs=1e-12)
    # inside the cell of nodes (i, j) .. (i+1, j+1), with the last wrapping to 0: the bilinear form
    rng = np.random.default_rng(0)
    for _ in range(30):
        i, j = rng.integers(0, n, 2)
        u, v = rng.random(2)
        g = np.zeros((n, n, 1))
        g[i, j], g[(i + 1) % n, j], g[i, (j + 1) % n], g[(i + 1) % n, (j + 1) % n] = 1.0, 2.0, 3.0, 5.0
        want = (1 - u) * (1 - v) * 1 + u * (1 - v) * 2 + (1 - u) * v * 3 + u * v * 5
        got = torus_interpolate(g, np.array([(i + u) * h + 2 * np.pi]), np.array([(j + v) * h - 2 * np.pi]))
        assert got[0, 0] == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("name", ["hexapod", "myriapod", "sidewinder"])
def test_kinematics_of_a_batch_equals_shape_by_shape(name):
    """The factored kinematics (phase-only parts once per distinct phase) changes nothing."""
    body = Body.from_robot(load_robot(name))
    pc, pb = shape_grid(8)
    pc, pb = pc.ravel(), pb.ravel()
    batch = kinematics(body, 0.65, 0.4, pc, pb)
    for i in range(0, pc.size, 5):
        one = kinematics(body, 0.65, 0.4, pc[i:i + 1], pb[i:i + 1])
        for field in ("r", "dr_c", "dr_b", "yaw", "foot_yaw", "nodes"):
            assert getattr(batch, field)[i] == pytest.approx(getattr(one, field)[0], abs=1e-15)
        assert np.array_equal(batch.stance[i], one.stance[0])


def test_pairwise_se2_product_equals_the_ordered_product():
    rng = np.random.default_rng(7)
    for steps in (1, 2, 5, 48, 241):
        xi = rng.normal(scale=0.4, size=(3, steps, 3))
        g = np.zeros((3, 3))
        for e in se2_exp(np.moveaxis(xi, -2, 0) * 0.05):
            g = compose(g, e)
        assert integrate(xi, 0.05) == pytest.approx(g, abs=1e-13)
