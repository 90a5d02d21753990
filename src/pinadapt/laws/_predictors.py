"""Filtered prediction errors shared by the indirect (§3.2) and composite (§3.3) laws.

f = λ_f / (p + λ_f). The filters are advanced exactly over each sample at the start of the next
one: the torque, held by the sampler, enters with its zero-order hold, and the continuous
signals (energy and momentum regressors, q̇) with a first-order hold between their two samples.
With exact parameters the prediction error is then zero up to O(dt²) interpolation, where a
zero-order hold of the continuous signals would leave an O(dt) bias for the estimator to fit.
The filter of a quantity whose time derivative enters (W_H, Yp) starts at its first sample, so
that f(ẋ) = λ_f (x − f(x)) holds from t = 0 with no initial transient.

A predictor computes its new filter values in :meth:`error` and keeps them only when the law's
step succeeds (:meth:`commit`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GainError
from ..parameters import Parameters


def _check_lambda(lam: float) -> float:
    lam = float(lam)
    if not math.isfinite(lam) or lam <= 0:
        raise GainError(f"lambda_f must be positive, got {lam}")
    return lam


class _Filter:
    """Exact sampled first-order filter f' = λ (x − f) for zero- and first-order holds."""

    def __init__(self, lam: float, dt: float) -> None:
        self.lam = _check_lambda(lam)
        self.a = math.exp(-self.lam * dt)
        self.b = 1.0 - self.a  # ZOH weight of x0
        self.c = 1.0 - self.b / (self.lam * dt)  # FOH weight of (x1 − x0)

    def zoh(self, f, x0):
        return self.a * f + self.b * x0

    def foh(self, f, x0, x1):
        return self.a * f + self.b * x0 + self.c * (x1 - x0)


class EnergyPredictor:
    """Scalar prediction error from energy conservation, (41)–(44).

    τ_fa = f(τᵀ q̇), w_f = λ_f (W_H − f(W_H)) [+ f(friction power row)], e_fa = w_f Θ̂ + w_0f − τ_fa.
    """

    def __init__(self, params: Parameters, lambda_f: float, dt: float) -> None:
        self.params = params
        self.filter = _Filter(lambda_f, dt)
        self.lam = self.filter.lam
        self._friction = bool(params.friction)
        self.reset()

    def reset(self) -> None:
        p = self.params.p
        self.fWH = np.zeros(p + 1)
        self.fpow = 0.0
        self.floss = np.zeros(p)
        self._prev: tuple | None = None
        self.w_f = np.zeros(p)
        self.e_fa = 0.0

    def error(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, float]:
        p, flt = self.params.p, self.filter
        w, w0 = self.params._energy(q, dq)
        x = np.append(w, w0)
        rl = self.params._power_loss(dq) if self._friction else self.floss
        if self._prev is None:
            fWH, fpow, floss = x, 0.0, np.zeros(p)
        else:
            x0, dq0, tau0, rl0 = self._prev
            fWH = flt.foh(self.fWH, x0, x)
            fpow = flt.foh(self.fpow, tau0.dot(dq0), tau0.dot(dq))
            floss = flt.foh(self.floss, rl0, rl) if self._friction else self.floss
        self._pending = (fWH, fpow, floss, x, dq, rl)
        wf = self.lam * (x[:p] - fWH[:p])
        if self._friction:
            wf = wf + floss
        w0f = self.lam * (x[p] - fWH[p])
        self.w_f = wf
        self.e_fa = float(wf.dot(theta) + w0f - fpow)
        return wf, self.e_fa

    def commit(self, tau: np.ndarray) -> None:
        fWH, fpow, floss, x, dq, rl = self._pending
        self.fWH, self.fpow, self.floss = fWH, fpow, floss
        self._prev = (x, dq, tau, rl)


class TorquePredictor:
    """Vector prediction error on filtered torques, (20)–(23), without q̈.

    W_f = λ_f (Yp − f(Yp)) + f(Z) from the momentum form; e_f = W_f Θ̂ + W_0f − f(τ).
    """

    def __init__(self, params: Parameters, lambda_f: float, dt: float) -> None:
        self.params = params
        self.filter = _Filter(lambda_f, dt)
        self.lam = self.filter.lam
        self.reset()

    def reset(self) -> None:
        n, p = self.params.nv, self.params.p
        self.fYp = np.zeros((n, p + 1))
        self.fZ = np.zeros((n, p + 1))
        self.ftau = np.zeros(n)
        self._prev: tuple | None = None
        self.W_f = np.zeros((n, p))
        self.e_f = np.zeros(n)

    def error(
        self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        p, flt = self.params.p, self.filter
        Yp, yp0, Z, z0 = self.params._momentum(q, dq)
        xp = np.column_stack([Yp, yp0])
        xz = np.column_stack([Z, z0])
        if self._prev is None:
            fYp, fZ, ftau = xp, np.zeros_like(xz), np.zeros(self.params.nv)
        else:
            xp0, xz0, tau0 = self._prev
            fYp = flt.foh(self.fYp, xp0, xp)
            fZ = flt.foh(self.fZ, xz0, xz)
            ftau = flt.zoh(self.ftau, tau0)
        self._pending = (fYp, fZ, ftau, xp, xz)
        Wf = self.lam * (xp - fYp) + fZ
        self.W_f = Wf[:, :p]
        self.e_f = self.W_f.dot(theta) + Wf[:, p] - ftau
        return self.W_f, self.e_f

    def commit(self, tau: np.ndarray) -> None:
        fYp, fZ, ftau, xp, xz = self._pending
        self.fYp, self.fZ, self.ftau = fYp, fZ, ftau
        self._prev = (xp, xz, tau)


def implicit_increment(
    theta: np.ndarray,
    dt: float,
    K: np.ndarray,
    g: np.ndarray,
    W_f: np.ndarray,
    R: float | np.ndarray,
    e: float | np.ndarray,
) -> np.ndarray:
    """Increment Θ̂(k+1) − Θ̂(k) of Θ̂̇ = −K [g + W_fᵀ R e(Θ̂)] over one sample, the prediction
    term taken implicitly.

    e(Θ̂) = W_f Θ̂ + c is linear in Θ̂; its gain K W_fᵀ R W_f is stiff in physical units
    (dt·K·|W_f|²·R ≫ 1 on the §6 arm), so forward Euler on it diverges. Backward Euler on the
    prediction term and forward Euler on g gives
    (I + dt K W_fᵀ R W_f) Θ̂(k+1) = Θ̂(k) − dt K [g + W_fᵀ R c].
    ``W_f`` is a row (scalar e, the energy form) or a matrix (vector e).
    """
    if W_f.ndim == 1:
        c = float(e) - W_f.dot(theta)
        u = (dt * float(R)) * K.dot(W_f)
        b = theta - dt * K.dot(g) - u * c
        new = b - u * (W_f.dot(b) / (1.0 + W_f.dot(u)))  # Sherman–Morrison
    else:
        c = e - W_f.dot(theta)
        RW = R.dot(W_f)
        M = np.eye(theta.size) + dt * K.dot(W_f.T.dot(RW))
        new = np.linalg.solve(M, theta - dt * K.dot(g + RW.T.dot(c)))
    return new - theta
