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
from scipy.linalg.lapack import dposv as _dposv

from pinadapt.errors import ControllerError, GainError
from pinadapt.model.parameters import Parameters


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

    #: the signals error() overwrites before the step is known to succeed (its scratch rows and
    #: _pending are rewritten by the next error() before use; the filter state moves in commit)
    signals = ("w_f", "e_fa")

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
        self._rl0 = np.zeros(p)
        self.w_f = np.zeros(p)
        self.e_fa = 0.0
        self._tau0 = np.zeros(self.params.nv)
        self._dq0 = np.zeros(self.params.nv)

    def error(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, float]:
        p, flt, H = self.params.p, self.filter, self._H
        self.params._energy_row(q, dq, H[2])  # [W_H, W_H0](k)
        rl = self.params._power_loss(dq) if self._friction else self.floss
        if not self._started:
            fWH, fpow, floss = H[2].copy(), 0.0, np.zeros(p)
        else:
            fWH = self._w_foh.dot(H)
            tau0 = self._tau0
            x0, x1 = float(tau0.dot(self._dq0)), float(tau0.dot(dq))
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
        # copies: the caller owns the arrays (an arm's driver refills its q̇ in place)
        self._dq0[:] = dq
        self._tau0[:] = tau
        self._started = True

    def applied(self, tau: np.ndarray) -> None:
        """The torque the plant received over the last sample, in place of the one committed."""
        self._tau0[:] = tau


class TorquePredictor:
    """Vector prediction error on filtered torques, (20)–(23), without q̈.

    W_f = λ_f (Yp − f(Yp)) + f(Z) from the momentum form; e_f = W_f Θ̂ + W_0f − f(τ). As in
    :class:`EnergyPredictor`, each regressor and its filter are the three slabs of one array,
    [f(X); X(k−1); X(k)] with the known column last, so the first-order hold is one product.
    """

    #: the signals error() overwrites before the step is known to succeed (its scratch rows and
    #: _pending are rewritten by the next error() before use; the filter state moves in commit)
    signals = ("W_f", "e_f")

    def __init__(self, params: Parameters, lambda_f: float, dt: float) -> None:
        self.params = params
        self.filter = _Filter(lambda_f, dt)
        self.lam = self.filter.lam
        flt = self.filter
        self._w_foh = np.array([flt.a, flt.b - flt.c, flt.c])
        self.reset()

    def reset(self) -> None:
        n, p = self.params.nv, self.params.p
        self._Yp = np.zeros((3, n, p + 1))
        self._Z = np.zeros((3, n, p + 1))
        self.ftau = np.zeros(n)
        self._started = False
        self._tau0 = np.zeros(n)
        self.W_f = np.zeros((n, p))
        self.e_f = np.zeros(n)

    def error(
        self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        p, flt, P, Zs = self.params.p, self.filter, self._Yp, self._Z
        Yp, yp0, Z, z0 = self.params._momentum(q, dq)
        P[2, :, :p], P[2, :, p] = Yp, yp0
        Zs[2, :, :p], Zs[2, :, p] = Z, z0
        if not self._started:
            fYp, fZ, ftau = P[2].copy(), np.zeros_like(P[2]), np.zeros(self.params.nv)
        else:
            w = self._w_foh
            fYp = w.dot(P.reshape(3, -1)).reshape(P.shape[1:])
            fZ = w.dot(Zs.reshape(3, -1)).reshape(P.shape[1:])
            ftau = flt.zoh(self.ftau, self._tau0)
        self._pending = (fYp, fZ, ftau)
        Wf = P[2] - fYp
        Wf *= self.lam
        Wf += fZ
        self.W_f = Wf[:, :p]
        self.e_f = self.W_f.dot(theta) + Wf[:, p] - ftau
        return self.W_f, self.e_f

    def commit(self, tau: np.ndarray) -> None:
        fYp, fZ, ftau = self._pending
        P, Zs = self._Yp, self._Z
        P[0], P[1] = fYp, P[2]
        Zs[0], Zs[1] = fZ, Zs[2]
        self.ftau = ftau
        self._tau0[:] = tau  # a copy: the caller owns the array step returned
        self._started = True

    def applied(self, tau: np.ndarray) -> None:
        """The torque the plant received over the last sample, in place of the one committed."""
        self._tau0[:] = tau


def implicit_increment(
    dt: float,
    K: np.ndarray,
    g: np.ndarray,
    w_f: np.ndarray,
    R: float,
    e: float,
) -> np.ndarray:
    """Increment Θ̂(k+1) − Θ̂(k) of Θ̂̇ = −K [g + w_fᵀ R e(Θ̂)] over one sample, the prediction
    term taken implicitly; w_f a row (the scalar, energy-based prediction error).

    e(Θ̂) = w_f Θ̂ + c is linear in Θ̂; its gain K w_fᵀ R w_f is stiff in physical units
    (dt·K·|w_f|²·R ≫ 1 on the §6 arm), so forward Euler on it diverges. Backward Euler on the
    prediction term and forward Euler on g gives
    (I + dt K w_fᵀ R w_f) Θ̂(k+1) = Θ̂(k) − dt K [g + w_fᵀ R c], which Sherman–Morrison reduces
    to ΔΘ̂ = −h − u (e − w_f h) / (1 + w_f u) with h = dt K g, u = dt R K w_fᵀ and e = e(Θ̂(k)).
    ``K`` is a matrix, or the diagonal of a diagonal one.
    """
    diag = K.ndim == 1
    h = dt * (K * g if diag else K.dot(g))
    u = (dt * float(R)) * (K * w_f if diag else K.dot(w_f))
    h += u * ((float(e) - float(w_f.dot(h))) / (1.0 + float(w_f.dot(u))))
    return -h


def implicit_increment_vector(
    dt: float,
    S: np.ndarray,
    g: np.ndarray,
    W_f: np.ndarray,
    R: np.ndarray,
    e: np.ndarray,
) -> np.ndarray:
    """The same for a vector prediction error e(Θ̂) = W_f Θ̂ + c (nv rows), with the gain given
    by its information matrix S = K⁻¹ (symmetric positive definite, R symmetric).

    (I + dt K W_fᵀ R W_f) Θ̂(k+1) = Θ̂(k) − dt K [g + W_fᵀ R c], multiplied by S, is
    (S + dt W_fᵀ R W_f) ΔΘ̂ = −dt (g + W_fᵀ R e(Θ̂(k))): one Cholesky solve of a positive
    definite system, no inverse of S.
    """
    RW = R.dot(W_f)
    A = S + dt * W_f.T.dot(RW)
    _, x, info = _dposv(A, g + RW.T.dot(e))
    if info != 0:
        raise ControllerError(
            "the implicit estimator step met a matrix S + dt W_f^T R W_f that is not positive "
            f"definite (LAPACK dposv info = {info}); its gain K must be symmetric positive "
            "definite"
        )
    return -dt * x
