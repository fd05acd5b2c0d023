"""Batched 3 x 3 symmetric linear algebra in closed form (many small systems at once).

A symmetric matrix is held by its 6 entries (n, 6) in PAIRS order (00, 01, 02, 11, 12, 22): the
solver's Jacobians and the normal loads' normal equations are such systems, and Cramer's rule on
(n,) arrays is several times cheaper than a batched LAPACK solve for 3 x 3.
"""

from __future__ import annotations

import numpy as np

PAIRS = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))


def entries(a: np.ndarray) -> np.ndarray:
    """(n, 3, 3) symmetric -> (n, 6) entries."""
    return a[:, PAIRS[0], PAIRS[1]]


def matrices(m: np.ndarray) -> np.ndarray:
    """(n, 6) entries -> (n, 3, 3)."""
    out = np.empty((m.shape[0], 3, 3))
    out[:, PAIRS[0], PAIRS[1]] = m
    out[:, PAIRS[1], PAIRS[0]] = m
    return out


def trace(m: np.ndarray) -> np.ndarray:
    return m[:, 0] + m[:, 3] + m[:, 5]


def solve(m: np.ndarray, b: np.ndarray, ridge=0.0) -> np.ndarray:
    """x (n, 3) with (M + ridge I) x = b, M symmetric by its entries m (n, 6): the adjugate over the
    determinant (a singular row gives the adjugate's product, 0 for b = 0)."""
    m00, m01, m02, m11, m12, m22 = m.T
    m00, m11, m22 = m00 + ridge, m11 + ridge, m22 + ridge
    c00, c01, c02 = m11 * m22 - m12 * m12, m02 * m12 - m01 * m22, m01 * m12 - m02 * m11
    c11, c12, c22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    inv = 1.0 / np.where(det != 0, det, 1.0)
    b0, b1, b2 = b[:, 0] * inv, b[:, 1] * inv, b[:, 2] * inv
    out = np.empty(b.shape)
    out[:, 0] = c00 * b0 + c01 * b1 + c02 * b2
    out[:, 1] = c01 * b0 + c11 * b1 + c12 * b2
    out[:, 2] = c02 * b0 + c12 * b1 + c22 * b2
    return out
