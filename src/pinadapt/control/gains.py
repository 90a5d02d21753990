"""Gains of the paper's laws, validated once, with the paper's symbols as names.

A scalar means that multiple of the identity, a 1-D array a diagonal matrix, a 2-D array is
taken as given. Matrices the paper requires symmetric positive definite (P_ll, P_cc, Γ, K_d) are
checked; those it requires positive definite diagonal (P_s, Γ1) are checked to be diagonal.
:class:`~pinadapt.LinearGains` also checks Lemma 1: Q_μ of (12) positive definite.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from pinadapt.errors import GainError, ShapeError

__all__ = [
    "LinearGains",
    "gain_matrix",
    "lemma1_mu_max",
    "q_mu",
]


def gain_matrix(
    value: object,
    n: int,
    name: str,
    *,
    diagonal: bool = False,
    allow_zero: bool = False,
) -> np.ndarray:
    """Normalise a gain to an (n, n) matrix and check it.

    ``allow_zero`` accepts a positive semi-definite gain (e.g. Γ1 = 0 turns Algorithm 3 into
    Algorithm 1, Remark 9).
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GainError(
            f"gain {name} must be a number, a vector of {n} or a {n}x{n} matrix, got {value!r}"
        ) from None
    if a.ndim == 0:
        a = float(a) * np.eye(n)
    elif a.ndim == 1:
        if a.shape != (n,):
            raise ShapeError(
                f"gain {name} has the wrong shape: expected ({n},) or ({n}, {n}), got {a.shape}"
            )
        a = np.diag(a)
    elif a.shape != (n, n):
        raise ShapeError(f"gain {name} has the wrong shape: expected ({n}, {n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise GainError(f"gain {name} contains NaN or infinity")
    if diagonal and np.any(a - np.diag(np.diag(a))):
        raise GainError(f"gain {name} must be diagonal (the paper requires a diagonal matrix)")
    if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise GainError(f"gain {name} must be symmetric, got {a.tolist()}")
    eig = np.linalg.eigvalsh(a)
    lo = eig.min()
    if (
        lo < 0
        or (lo == 0 and not allow_zero)
        or (not allow_zero and lo <= 1e-14 * max(1.0, eig.max()))
    ):
        need = "positive semi-definite" if allow_zero else "positive definite"
        raise GainError(
            f"gain {name} must be symmetric {need}; its smallest eigenvalue is {lo:.6g}"
        )
    return a


def q_mu(P_ll: np.ndarray, P_cc: np.ndarray, Gamma: np.ndarray, mu: float) -> np.ndarray:
    """Q_μ of (12), in the coordinates x̃ = [q̃̇; q̃]."""
    Gi = np.linalg.inv(Gamma)
    Pci = np.linalg.inv(P_cc)
    top_left = P_ll + P_cc @ Gi @ P_cc
    top_right = P_ll @ Pci @ Gamma
    bottom_right = Gamma @ Pci @ P_ll @ Pci @ Gamma - mu * P_cc
    Q = np.block([[top_left, top_right], [top_right.T, bottom_right]])
    return 0.5 * (Q + Q.T)


def lemma1_mu_max(P_ll: np.ndarray, P_cc: np.ndarray, Gamma: np.ndarray) -> float:
    """Largest μ with Q_μ > 0 (Lemma 1): Q_0 − μ diag(0, P_cc) > 0 ⇔ μ < 1 / ν_max."""
    n = P_ll.shape[0]
    Q0 = q_mu(P_ll, P_cc, Gamma, 0.0)
    B = np.zeros_like(Q0)
    B[n:, n:] = P_cc
    nu = scipy.linalg.eigh(B, Q0, eigvals_only=True)
    return float(1.0 / nu.max())


@dataclass(frozen=True)
class LinearGains:
    """P_ll, P_cc, Γ and μ of (8)–(12), shared by every law of the paper.

    Derived: Λ = P12 = P_cc⁻¹ Γ (error-surface slope) and K = P_ll + P_cc Γ⁻¹ P_cc (damping on s),
    so that τ_l = −K s + P_cc q̃ (10).
    """

    P_ll: np.ndarray
    P_cc: np.ndarray
    Gamma: np.ndarray
    mu: float = 0.0
    Lambda: np.ndarray = field(init=False, repr=False)
    K: np.ndarray = field(init=False, repr=False)

    @classmethod
    def create(
        cls, n: int, P_ll: object, P_cc: object, Gamma: object, mu: object = 0.0
    ) -> LinearGains:
        return cls(
            gain_matrix(P_ll, n, "P_ll"),
            gain_matrix(P_cc, n, "P_cc"),
            gain_matrix(Gamma, n, "Gamma"),
            float(mu),  # type: ignore[arg-type]
        )

    def __post_init__(self) -> None:
        if not np.isfinite(self.mu) or self.mu < 0:
            raise GainError(f"mu must be a finite number >= 0, got {self.mu}")
        Lambda = np.linalg.solve(self.P_cc, self.Gamma)
        K = self.P_ll + self.P_cc @ np.linalg.solve(self.Gamma, self.P_cc)
        object.__setattr__(self, "Lambda", Lambda)
        object.__setattr__(self, "K", 0.5 * (K + K.T))
        if self.mu > 0:
            Q = q_mu(self.P_ll, self.P_cc, self.Gamma, self.mu)
            if np.linalg.eigvalsh(Q).min() <= 0:
                mu_max = lemma1_mu_max(self.P_ll, self.P_cc, self.Gamma)
                raise GainError(
                    f"Lemma 1 fails: Q_mu of (12) is not positive definite for mu = {self.mu:g}; "
                    f"with these P_ll, P_cc, Gamma the largest mu that works is {mu_max:.6g} "
                    "(strictly below it)"
                )

    @property
    def mu_max(self) -> float:
        return lemma1_mu_max(self.P_ll, self.P_cc, self.Gamma)

    def to_dict(self) -> dict:
        return {
            "P_ll": self.P_ll.tolist(),
            "P_cc": self.P_cc.tolist(),
            "Gamma": self.Gamma.tolist(),
            "mu": self.mu,
        }
