"""The classic closed-form dynamics of the planar two-link arm, written out by hand.

An oracle independent of Pinocchio. Angles from the horizontal, q2 relative to link 1, motion in
a vertical plane under gravity g. θ = (θ1, θ2, θ3) = (m2, m2 l_c2² + I2, m2 l_c2), the paper's
unknowns of §6; link 1 is known.
"""

from __future__ import annotations

import numpy as np

L1, LC1, M1, I1 = 0.432, 0.216, 15.91, 0.247
M2, LC2, I2 = 11.36, 0.216, 0.177
GRAV = 9.81
THETA_NOMINAL = np.array([M2, M2 * LC2**2 + I2, M2 * LC2])


def D(q, th):
    c2 = np.cos(q[1])
    t1, t2, t3 = th
    d11 = M1 * LC1**2 + I1 + t1 * L1**2 + t2 + 2 * L1 * t3 * c2
    d12 = t2 + L1 * t3 * c2
    return np.array([[d11, d12], [d12, t2]])


def C(q, dq, th):
    h = L1 * th[2] * np.sin(q[1])
    return np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])


def Ddot(q, dq, th):
    h = L1 * th[2] * np.sin(q[1])
    return np.array([[-2 * h * dq[1], -h * dq[1]], [-h * dq[1], 0.0]])


def G(q, th):
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    return np.array([(M1 * LC1 + th[0] * L1) * GRAV * c1 + th[2] * GRAV * c12, th[2] * GRAV * c12])


def kinetic(q, dq, th):
    return 0.5 * dq @ D(q, th) @ dq


def potential(q, th):
    s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
    return GRAV * (M1 * LC1 * s1 + th[0] * L1 * s1 + th[2] * s12)


def passive_regressor(q, dq, v, dv):
    """W (2×3) and W0 (2,) with W θ + W0 = D v̇ + C(q, q̇) v + G, column by column by hand."""
    c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
    a1, a2 = dv
    W = np.array(
        [
            [
                L1**2 * a1 + L1 * GRAV * c1,
                a1 + a2,
                L1 * c2 * (2 * a1 + a2)
                - L1 * s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1])
                + GRAV * c12,
            ],
            [0.0, a1 + a2, L1 * c2 * a1 + L1 * s2 * dq[0] * v[0] + GRAV * c12],
        ]
    )
    W0 = np.array([(M1 * LC1**2 + I1) * a1 + M1 * LC1 * GRAV * c1, 0.0])
    return W, W0


def affine_regressor(f):
    """Columns of an expression affine in θ: f(e_k) − f(0), and f(0)."""
    f0 = np.atleast_1d(f(np.zeros(3)))
    cols = [np.atleast_1d(f(np.eye(3)[k])) - f0 for k in range(3)]
    return np.stack(cols, axis=-1), f0
