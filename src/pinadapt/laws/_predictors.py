"""Filtered prediction errors shared by the indirect (§3.2) and composite (§3.3) laws.

f = λ_f / (p + λ_f). Filters advance exactly for a sample-held input (see laws.base). The filter
of a quantity whose time derivative enters (W_H, Yp) starts at its value at the first step, so
that f(ẋ) = λ_f (x − f(x)) holds from t = 0 with no initial transient.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GainError
from ..parameters import Parameters


def zoh_rate(lam: float, dt: float) -> float:
    """The factor α with f(k+1) = f(k) + dt·α (x(k) − f(k)) exact for a held input."""
    return -math.expm1(-lam * dt) / dt


def _check_lambda(lam: float) -> float:
    lam = float(lam)
    if not math.isfinite(lam) or lam <= 0:
        raise GainError(f"lambda_f must be positive, got {lam}")
    return lam


class EnergyPredictor:
    """Scalar prediction error from energy conservation, (41)–(44).

    τ_fa = f(τᵀ q̇), w_f = λ_f (W_H − f(W_H)) [+ f(friction power row)], e_fa = w_f Θ̂ + w_0f − τ_fa.
    """

    def __init__(self, params: Parameters, lambda_f: float, dt: float) -> None:
        self.params = params
        self.lam = _check_lambda(lambda_f)
        self.alpha = zoh_rate(self.lam, dt)
        p = params.p
        self.fWH = np.zeros(p + 1)
        self.fpow = np.zeros(1)
        self.floss = np.zeros(p)
        self._friction = bool(params.friction)
        self.reset()

    def reset(self) -> None:
        self.fWH[:] = 0.0
        self.fpow[:] = 0.0
        self.floss[:] = 0.0
        self._started = False
        self.w_f = np.zeros(self.params.p)
        self.e_fa = 0.0

    def arrays(self) -> list[np.ndarray]:
        return [self.fWH, self.fpow, self.floss]

    def error(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, float]:
        p = self.params.p
        w, w0 = self.params._energy(q, dq)
        x = self._x = np.append(w, w0)
        if not self._started:
            self.fWH[:] = x
            self._started = True
        self._rloss = self.params._power_loss(dq) if self._friction else None
        wf = self.lam * (x[:p] - self.fWH[:p])
        if self._friction:
            wf += self.floss
        w0f = self.lam * (x[p] - self.fWH[p])
        self.w_f = wf
        self.e_fa = float(wf @ theta + w0f - self.fpow[0])
        return wf, self.e_fa

    def rates(self, tau: np.ndarray, dq: np.ndarray) -> list[np.ndarray]:
        a = self.alpha
        rloss = self._rloss if self._rloss is not None else self.floss
        return [
            a * (self._x - self.fWH),
            a * (np.array([tau @ dq]) - self.fpow),
            a * (rloss - self.floss),
        ]


class TorquePredictor:
    """Vector prediction error on filtered torques, (20)–(23), without q̈.

    W_f = λ_f (Yp − f(Yp)) + f(Z) from the momentum form; e_f = W_f Θ̂ + W_0f − f(τ).
    """

    def __init__(self, params: Parameters, lambda_f: float, dt: float) -> None:
        self.params = params
        self.lam = _check_lambda(lambda_f)
        self.alpha = zoh_rate(self.lam, dt)
        n, p = params.nv, params.p
        self.fYp = np.zeros((n, p + 1))
        self.fZ = np.zeros((n, p + 1))
        self.ftau = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        self.fYp[:] = 0.0
        self.fZ[:] = 0.0
        self.ftau[:] = 0.0
        self._started = False
        self.W_f = np.zeros((self.params.nv, self.params.p))
        self.e_f = np.zeros(self.params.nv)

    def arrays(self) -> list[np.ndarray]:
        return [self.fYp, self.fZ, self.ftau]

    def error(
        self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        p = self.params.p
        Yp, yp0, Z, z0 = self.params._momentum(q, dq)
        self._xp = np.column_stack([Yp, yp0])
        self._xz = np.column_stack([Z, z0])
        if not self._started:
            self.fYp[:] = self._xp
            self._started = True
        Wf = self.lam * (self._xp - self.fYp) + self.fZ
        self.W_f = Wf[:, :p]
        self.e_f = self.W_f @ theta + Wf[:, p] - self.ftau
        return self.W_f, self.e_f

    def rates(self, tau: np.ndarray) -> list[np.ndarray]:
        a = self.alpha
        return [a * (self._xp - self.fYp), a * (self._xz - self.fZ), a * (tau - self.ftau)]


def implicit_rate(
    theta: np.ndarray,
    dt: float,
    K: np.ndarray,
    g: np.ndarray,
    W_f: np.ndarray,
    R: float | np.ndarray,
    e: float | np.ndarray,
) -> np.ndarray:
    """Rate of Θ̂̇ = −K [g + W_fᵀ R e(Θ̂)] over one sample, prediction term taken implicitly.

    e(Θ̂) = W_f Θ̂ + c is linear in Θ̂; its gain K W_fᵀ R W_f is stiff in physical units
    (dt·K·|W_f|²·R ≫ 1 on the §6 arm), so forward Euler on it diverges. Backward Euler on the
    prediction term and forward Euler on g gives
    (I + dt K W_fᵀ R W_f) Θ̂(k+1) = Θ̂(k) − dt K [g + W_fᵀ R c], returned as (Θ̂(k+1) − Θ̂(k))/dt.
    ``W_f`` is a row (scalar e, the energy form) or a matrix (vector e).
    """
    if W_f.ndim == 1:
        c = float(e) - W_f @ theta
        u = dt * float(R) * (K @ W_f)
        b = theta - dt * (K @ g) - u * c
        new = b - u * ((W_f @ b) / (1.0 + W_f @ u))  # Sherman–Morrison
    else:
        c = e - W_f @ theta
        RW = R @ W_f
        M = np.eye(theta.size) + dt * K @ (W_f.T @ RW)
        new = np.linalg.solve(M, theta - dt * (K @ (g + RW.T @ c)))
    return (new - theta) / dt
