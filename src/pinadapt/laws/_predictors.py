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

    The energy row and its filter live in the rows of one array, [f(W_H); W_H(k−1); W_H(k)], so
    that the first-order hold is a single product with its three weights.
    """

    def __init__(self, params: Parameters, lambda_f: float, dt: float) -> None:
        self.params = params
        self.filter = _Filter(lambda_f, dt)
        self.lam = self.filter.lam
        flt = self.filter
        self._w_foh = np.array([flt.a, flt.b - flt.c, flt.c])  # a f + b x0 + c (x1 − x0)
        self._lam_vec = np.full(params.p + 1, self.lam)
        self._friction = bool(params.friction)
        self.reset()

    def reset(self) -> None:
        p = self.params.p
        self._H = np.zeros((3, p + 1))
        self.fpow = 0.0
        self.floss = np.zeros(p)
        self._started = False
        self._prev_pow: tuple[np.ndarray, np.ndarray] | None = None
        self._rl0 = np.zeros(p)
        self.w_f = np.zeros(p)
        self.e_fa = 0.0

    def error(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, float]:
        p, flt, H = self.params.p, self.filter, self._H
        self.params._energy_row(q, dq, H[2])  # [W_H, W_H0](k)
        rl = self.params._power_loss(dq) if self._friction else self.floss
        if not self._started:
            fWH, fpow, floss = H[2].copy(), 0.0, np.zeros(p)
        else:
            fWH = self._w_foh.dot(H)
            dq0, tau0 = self._prev_pow
            x0, x1 = float(tau0.dot(dq0)), float(tau0.dot(dq))
            fpow = flt.a * self.fpow + flt.b * x0 + flt.c * (x1 - x0)
            floss = flt.foh(self.floss, self._rl0, rl) if self._friction else self.floss
        self._pending = (fWH, fpow, floss, dq, rl)
        d = H[2] - fWH
        d *= self._lam_vec  # λ_f (W_H − f(W_H)), W_H0 last
        wf = d[:p]
        if self._friction:
            wf = wf + floss
        self.w_f = wf
        self.e_fa = float(wf.dot(theta)) + float(d[p]) - fpow
        return wf, self.e_fa

    def commit(self, tau: np.ndarray) -> None:
        fWH, fpow, floss, dq, rl = self._pending
        H = self._H
        H[0] = fWH
        H[1] = H[2]
        self.fpow, self.floss, self._rl0 = fpow, floss, rl
        self._prev_pow = (dq, tau)
        self._started = True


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
    For a row W_f (scalar e, the energy form) Sherman–Morrison reduces this to
    ΔΘ̂ = −h − u (e − W_f h) / (1 + W_f u) with h = dt K g, u = dt R K W_fᵀ; a matrix W_f (vector
    e) is solved directly. ``K`` is a matrix, or the diagonal of a diagonal one.
    """
    diag = K.ndim == 1
    if W_f.ndim == 1:
        h = dt * (K * g if diag else K.dot(g))
        u = (dt * float(R)) * (K * W_f if diag else K.dot(W_f))
        h += u * ((float(e) - float(W_f.dot(h))) / (1.0 + float(W_f.dot(u))))
        return -h
    K = np.diag(K) if diag else K
    c = e - W_f.dot(theta)
    RW = R.dot(W_f)
    M = np.eye(theta.size) + dt * K.dot(W_f.T.dot(RW))
    return np.linalg.solve(M, theta - dt * K.dot(g + RW.T.dot(c))) - theta
