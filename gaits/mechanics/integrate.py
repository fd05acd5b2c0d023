"""SE(2) integration of body velocities along a gait path (paper eqs. 9-11).

g(t) = integral of T_e L_g xi: over one cycle the body frame moves by the ordered product of
the exponentials of xi * h for each step (exact for a velocity constant over the step).
Poses are (x, y, theta) in the body frame at the start of the cycle.
"""

from __future__ import annotations

import numpy as np


def se2_exp(xi: np.ndarray) -> np.ndarray:
    """exp of twists xi (..., 3) = (v_x, v_y, omega) * step, as poses (..., 3)."""
    vx, vy, th = xi[..., 0], xi[..., 1], xi[..., 2]
    small = np.abs(th) < 1e-6
    ts = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(ts) / ts)  # sin(t)/t
    b = np.where(small, th / 2.0 - th ** 3 / 24.0, (1.0 - np.cos(ts)) / ts)  # (1-cos t)/t
    return np.stack((a * vx - b * vy, b * vx + a * vy, th), axis=-1)


def compose(g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
    """g1 * g2 for poses (..., 3): g2 expressed in g1's frame."""
    c, s = np.cos(g1[..., 2]), np.sin(g1[..., 2])
    return np.stack((g1[..., 0] + c * g2[..., 0] - s * g2[..., 1],
                     g1[..., 1] + s * g2[..., 0] + c * g2[..., 1],
                     g1[..., 2] + g2[..., 2]), axis=-1)


def inverse(g: np.ndarray) -> np.ndarray:
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    return np.stack((-c * g[..., 0] - s * g[..., 1], s * g[..., 0] - c * g[..., 1], -g[..., 2]), axis=-1)


def integrate(xi: np.ndarray, step: float) -> np.ndarray:
    """Net pose of the product of exponentials of xi[..., i, :] * step, i in order (the product is
    associative: neighbours are composed pairwise, log2 of the steps rounds of vectorised products)."""
    g = se2_exp(np.moveaxis(xi, -2, 0) * step)
    if g.shape[0] == 0:
        return np.zeros(xi.shape[:-2] + (3,))
    while g.shape[0] > 1:
        pairs = compose(g[0:-1:2], g[1::2])
        g = np.concatenate((pairs, g[-1:])) if g.shape[0] % 2 else pairs
    return g[0]
