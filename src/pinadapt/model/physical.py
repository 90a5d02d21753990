"""Physical consistency of a body's ten inertial parameters, and their physical read-out.

A body's parameters in Pinocchio's order, π = [m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz,
I_zz] (h = m c the first moment, Ī the rotational inertia about the body frame's origin), are
realisable by a mass distribution iff the 4×4 pseudo-inertia

    P(π) = [[Σ, h], [hᵀ, m]],   Σ = ½ tr(Ī) I₃ − Ī   (the second moment ∫ r rᵀ dm)

is positive semi-definite (Wensing, Kim & Slotine, "Linear matrix inequalities for physically
consistent inertial parameter identification", RA-L 2017). P is linear in π, which makes the
consistent set a convex cone and lets :mod:`pinadapt.control.adaptation` project onto it and adapt on
it. This is Pinocchio's own ``pin.PseudoInertia`` (same matrix, same order; tested), written out
as one 16 × 10 matrix so that the hot path builds P with one product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinadapt.errors import ParameterError
from pinadapt.validation import as_vector

__all__ = [
    "PSEUDO_MAP",
    "BodyEstimate",
    "from_pseudo_inertia",
    "inertia_about_com",
    "is_consistent",
    "min_eigenvalue",
    "pseudo_inertia",
    "read_out",
]


def _pseudo_map() -> np.ndarray:
    """The 16 × 10 matrix with P(π).ravel() = PSEUDO_MAP @ π."""
    M = np.zeros((4, 4, 10))
    M[3, 3, 0] = 1.0  # m
    for k in range(3):  # h
        M[k, 3, 1 + k] = M[3, k, 1 + k] = 1.0
    # Ī = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] at columns 4..9
    idx = {(0, 0): 4, (0, 1): 5, (1, 1): 6, (0, 2): 7, (1, 2): 8, (2, 2): 9}
    for (a, b), col in idx.items():
        if a == b:
            # Σ_aa = ½ tr(Ī) − Ī_aa: +½ for each diagonal inertia, −1 for its own
            for d in range(3):
                M[d, d, col] += 0.5
            M[a, a, col] -= 1.0
        else:
            M[a, b, col] = M[b, a, col] = -1.0
    return M.reshape(16, 10)


#: P(π).ravel() = PSEUDO_MAP @ π for a body's ten parameters π.
PSEUDO_MAP = _pseudo_map()
#: π = PSEUDO_INV @ P.ravel() for a symmetric P (the left inverse of PSEUDO_MAP).
PSEUDO_INV = np.linalg.pinv(PSEUDO_MAP)


def _as_params(pi: object, name: str = "pi") -> np.ndarray:
    return as_vector(pi, 10, name)


def pseudo_inertia(pi: object) -> np.ndarray:
    """The 4×4 pseudo-inertia P(π) = [[½ tr(Ī) I − Ī, h], [hᵀ, m]] of ten body parameters."""
    return (PSEUDO_MAP @ _as_params(pi)).reshape(4, 4)


def from_pseudo_inertia(P: object) -> np.ndarray:
    """The ten parameters π of a symmetric 4×4 pseudo-inertia (the inverse of
    :func:`pseudo_inertia`)."""
    P = np.asarray(P, dtype=float)
    if P.shape != (4, 4):
        raise ParameterError(f"a pseudo-inertia is 4x4, got shape {P.shape}")
    return PSEUDO_INV @ (0.5 * (P + P.T)).ravel()


def min_eigenvalue(pi: object) -> float:
    """Smallest eigenvalue of P(π) [kg m² for the Σ block, kg for m]: ≥ 0 iff π is physically
    consistent; > 0 iff the body is a proper (non-degenerate) mass distribution."""
    return float(np.linalg.eigvalsh(pseudo_inertia(pi))[0])


def is_consistent(pi: object, tol: float = 0.0) -> bool:
    """True iff P(π) ⪰ −tol·I (``tol`` ≥ 0 admits rounding): π is realisable by a mass
    distribution (m ≥ 0, the inertia about the centre of mass positive semi-definite with its
    triangle inequalities)."""
    return min_eigenvalue(pi) >= -float(tol)


def inertia_about_com(mass: float, h: np.ndarray, I_origin: np.ndarray) -> np.ndarray:
    """Ī_c = Ī_o − m (‖c‖² I − c cᵀ) with c = h/m (the parallel-axis theorem)."""
    if mass == 0.0:
        return np.array(I_origin, dtype=float)
    c = np.asarray(h, dtype=float) / mass
    return np.asarray(I_origin, dtype=float) - mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


def _inertia_origin(pi: np.ndarray) -> np.ndarray:
    ixx, ixy, iyy, ixz, iyz, izz = pi[4:]
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class BodyEstimate:
    """Ten parameters of one body read as physical quantities (body frame, SI units).

    ``com`` is h/m [m] (NaN when m = 0), ``inertia_com`` the rotational inertia about the centre
    of mass [kg m²], ``min_eigenvalue`` that of the pseudo-inertia, ``consistent`` whether it is
    ≥ 0 (up to 1e-12 of the body's scale).
    """

    body: str
    mass: float
    com: np.ndarray
    inertia_com: np.ndarray
    min_eigenvalue: float
    consistent: bool
    params: np.ndarray

    def to_dict(self) -> dict:
        return {
            "body": self.body,
            "mass": self.mass,
            "com": self.com.tolist(),
            "inertia_com": self.inertia_com.tolist(),
            "min_eigenvalue": self.min_eigenvalue,
            "consistent": self.consistent,
            "params": self.params.tolist(),
        }


def read_out(pi: object, body: str = "") -> BodyEstimate:
    """Mass, centre of mass, inertia about the centre of mass and consistency of ``pi``."""
    pi = _as_params(pi)
    m = float(pi[0])
    h = pi[1:4]
    Io = _inertia_origin(pi)
    com = h / m if m != 0.0 else np.full(3, np.nan)
    lam = min_eigenvalue(pi)
    scale = max(abs(m), float(np.abs(Io).max()), 1e-300)
    return BodyEstimate(
        body=body,
        mass=m,
        com=com,
        inertia_com=inertia_about_com(m, h, Io),
        min_eigenvalue=lam,
        consistent=lam >= -1e-12 * scale,
        params=pi.copy(),
    )
